// Checkpoint writers and readers (checkpoint.h).
#include "ukmd/pipeline/run/checkpoint.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "ukmd/engine/check.h"

namespace ukmd::pipeline {

using nlohmann::json;

namespace {

[[noreturn]] void refuse(const std::string& file, const std::string& why) {
  throw InputError("[pipeline] checkpoint " + file + " " + why);
}

// f(parsed text); bad JSON, a missing key or a value of the wrong kind is refused naming `file`.
template <class F>
auto read_checkpoint(std::string_view text, const std::string& file, F&& f) {
  try {
    return f(json::parse(text));
  } catch (const json::exception& e) {
    refuse(file, std::string("is malformed: ") + e.what());
  }
}

bool indices_in_range(const std::vector<int32_t>& v, int32_t n) {
  return std::all_of(v.begin(), v.end(), [&](int32_t i) { return i >= 0 && i < n; });
}

// A float field: a number within float's range. A larger one would read as infinity, write
// as null and no longer read back, so it is refused here.
float finite_float(const json& j) {
  const double v = j.get<double>();
  if (!(std::abs(v) <= double(std::numeric_limits<float>::max())))
    throw json::type_error::create(302, "a number beyond float's range: " + j.dump(), &j);
  return float(v);
}
std::vector<float> finite_floats(const json& j) {
  if (!j.is_array()) throw json::type_error::create(302, "a list of numbers must be an array", &j);
  std::vector<float> out;
  out.reserve(j.size());
  for (const json& e : j) out.push_back(finite_float(e));
  return out;
}

json vec(const Vec3f& v) { return json::array({v.x(), v.y(), v.z()}); }
Vec3f vec3f(const json& j) {
  if (!j.is_array() || j.size() != 3)
    throw json::type_error::create(302, "a 3-vector must be an array of 3 numbers", &j);
  return {finite_float(j.at(0)), finite_float(j.at(1)), finite_float(j.at(2))};
}

json annotation_json(const TypeAnnotation& a) {
  json j = {{"iteration", a.iteration}, {"group_loss", a.group_loss}, {"axis", vec(a.axis)}, {"pivot", vec(a.pivot)},
            {"group", a.group},         {"values", a.values},         {"errors", a.errors}};
  if (!a.local.empty()) j["local"] = a.local;
  if (!a.reconstruction.empty()) j["reconstruction"] = a.reconstruction;
  return j;
}

TypeAnnotation annotation_from(const json& j) {
  TypeAnnotation a;
  a.iteration = j.at("iteration").get<int>();
  a.group_loss = j.at("group_loss").get<double>();
  a.axis = vec3f(j.at("axis"));
  a.pivot = vec3f(j.at("pivot"));
  a.group = j.at("group").get<std::vector<int32_t>>();
  a.values = finite_floats(j.at("values"));
  a.errors = finite_floats(j.at("errors"));
  if (j.contains("local")) a.local = finite_floats(j.at("local"));
  if (j.contains("reconstruction")) a.reconstruction = finite_floats(j.at("reconstruction"));
  return a;
}

// An annotation of a run of n joints: its group names joints of the run, and its validation
// holds a value and an error per member (motion_range needs at least one).
bool fits_run(const TypeAnnotation& a, int32_t n) {
  return !a.group.empty() && indices_in_range(a.group, n) && !a.values.empty() && a.values.size() == a.errors.size() &&
         (a.local.empty() || a.local.size() == a.errors.size()) &&
         (a.reconstruction.empty() || a.reconstruction.size() == a.errors.size());
}

}  // namespace

std::string run_checkpoint_json(const RunCheckpoint& r) {
  return json{{"input", r.input.string()}, {"config", run_config_to_json(r.config)}}.dump(1);
}

RunCheckpoint parse_run_checkpoint(std::string_view text, const std::string& file) {
  return read_checkpoint(text, file, [&](const json& j) {
    RunCheckpoint r;
    r.input = j.at("input").get<std::string>();
    const json& c = j.at("config");
    try {
      r.config = RunConfig::make(c.at("profile").get<std::string>());
      apply_keys_absent_from(c, r.config);
      apply_run_config_json(c, r.config);
      r.config.validate();
    } catch (const std::invalid_argument& e) {
      refuse(file, std::string("holds an unusable configuration: ") + e.what());
    }
    return r;
  });
}

std::string grouping_checkpoint_json(const Grouping& g) {
  return json{{"n", g.n}, {"distance", g.distance}, {"clusters", g.clusters}, {"epochs", g.epochs}}.dump();
}

Grouping parse_grouping_checkpoint(std::string_view text, int32_t n, const std::string& file) {
  Grouping g = read_checkpoint(text, file, [](const json& j) {
    Grouping x;
    x.n = j.at("n").get<int32_t>();
    x.distance = j.at("distance").get<std::vector<double>>();
    x.clusters = j.at("clusters").get<std::vector<std::vector<int32_t>>>();
    x.epochs = j.at("epochs").get<int64_t>();
    return x;
  });
  if (g.n != n) refuse(file, "has " + std::to_string(g.n) + " joints, the run " + std::to_string(n));
  if (g.distance.size() != size_t(n) * size_t(n) || g.clusters.size() != size_t(n))
    refuse(file, "does not hold n x n distances and n clusters");
  for (const auto& c : g.clusters)
    if (!indices_in_range(c, n)) refuse(file, "has a cluster member outside 0.." + std::to_string(n - 1));
  return g;
}

std::string stage_checkpoint_json(const StageCheckpoint& s) {
  json j = json::object();
  if (s.alpha) j["alpha"] = *s.alpha;
  if (s.encoder_loss) j["encoder_loss"] = *s.encoder_loss;
  json arr = json::array();
  for (const TypeAnnotation& a : s.joints) arr.push_back(annotation_json(a));
  j["joints"] = std::move(arr);
  return j.dump();
}

StageCheckpoint parse_stage_checkpoint(std::string_view text, MotionType type, const RangeConfig& range, int32_t n,
                                       const std::string& file) {
  StageCheckpoint s = read_checkpoint(text, file, [&](const json& j) {
    StageCheckpoint x;
    for (const json& e : j.at("joints")) x.joints.push_back(annotation_from(e));
    if (j.contains("alpha")) x.alpha = j.at("alpha").get<double>();
    if (j.contains("encoder_loss")) x.encoder_loss = j.at("encoder_loss").get<double>();
    return x;
  });
  if (s.joints.size() != size_t(n))
    refuse(file, "has " + std::to_string(s.joints.size()) + " joints, the run " + std::to_string(n));
  for (TypeAnnotation& a : s.joints) {
    if (!fits_run(a, n)) refuse(file, "has a joint whose group or validation does not fit the run");
    a.range = motion_range(type, a.values, a.errors, range);
  }
  return s;
}

}  // namespace ukmd::pipeline
