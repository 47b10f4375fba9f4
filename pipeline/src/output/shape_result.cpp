// shapes/<id>.json written and read (shape_result.h).
#include "ukmd/pipeline/output/shape_result.h"

#include <cmath>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "ukmd/engine/check.h"

namespace ukmd::pipeline {

using nlohmann::json;

namespace {

json vec(const Vec3d& v) { return json::array({v.x(), v.y(), v.z()}); }
Vec3d vec3(const json& j) {
  if (!j.is_array() || j.size() != 3)
    throw std::invalid_argument("a 3-vector is not an array of 3 numbers: " + j.dump());
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}
std::array<double, 2> pair_of(const json& j) {
  if (!j.is_array() || j.size() != 2) throw std::invalid_argument("a range is not an array of 2 numbers: " + j.dump());
  return {j[0].get<double>(), j[1].get<double>()};
}
MotionType type_at(const json& j, const char* key) { return motion_from_name(j.at(key).get<std::string>()); }

json gt_json(const PartResult::GroundTruthResult& g) {
  return {{"type", motion_name(g.type)},
          {"axis", vec(g.axis)},
          {"origin", vec(g.origin)},
          {"range", {g.lo, g.hi}},
          {"range_rebased", {g.rebased_lo, g.rebased_hi}}};
}

PartResult::GroundTruthResult gt_from(const json& j) {
  PartResult::GroundTruthResult g;
  g.type = type_at(j, "type");
  g.axis = vec3(j.at("axis"));
  g.origin = vec3(j.at("origin"));
  const auto r = pair_of(j.at("range")), rb = pair_of(j.at("range_rebased"));
  g.lo = r[0], g.hi = r[1];
  g.rebased_lo = rb[0], g.rebased_hi = rb[1];
  return g;
}

json part_json(const PartResult& p) {
  json j = {{"mobility_index", p.mobility_index},
            {"filtered_index", p.filtered_index},
            {"name", p.name},
            {"type", motion_name(p.type)},
            {"motion", motion_name(p.motion)},
            {"axis", vec(p.axis)},
            {"origin", vec(p.origin)},
            {"origin_used", p.origin_used},
            {"symmetry_axis", p.symmetry_axis},
            {"contact_pivot", p.contact_pivot},
            {"contact_axis", p.contact_axis},
            {"frame_axis", p.frame_axis},
            {"off_face", p.off_face},
            {"sideways_turn", p.sideways_turn},
            {"range", {p.lo, p.hi}},
            {"units", p.motion == MotionType::kRotation ? "radians" : "length"},
            {"moving_group", p.moving_group},
            {"base", p.base},
            {"confidence",
             {{"rotation", p.confidence.rotation},
              {"translation", p.confidence.translation},
              {"joint", p.confidence.joint},
              {"moving", p.confidence.moving},
              {"base", p.confidence.base}}},
            {"chosen_iteration", {{"rotation", p.chosen_rotation}, {"translation", p.chosen_translation}}},
            {"group", p.group},
            {"n_valid", p.n_valid},
            {"n_bins", p.n_bins},
            {"root", p.root},
            {"support", p.support},
            {"sigma", p.sigma},
            {"part_diag", p.part_diag},
            {"pose_offset", p.pose_offset},
            {"gt", gt_json(p.gt)}};
  if (p.trust) {
    const auto& t = *p.trust;
    j["trust"] = {{"value", t[0]}, {"agreement", t[1]}, {"margin", t[2]}, {"fit", t[3]}};
  }
  if (p.blocked) j["blocked"] = {{"rotation", (*p.blocked)[0]}, {"translation", (*p.blocked)[1]}};
  return j;
}

PartResult part_from(const json& j) {
  PartResult p;
  p.mobility_index = j.at("mobility_index").get<int32_t>();
  p.filtered_index = j.at("filtered_index").get<int32_t>();
  p.name = j.at("name").get<std::string>();
  p.type = type_at(j, "type");
  p.motion = type_at(j, "motion");
  p.axis = vec3(j.at("axis"));
  p.origin = vec3(j.at("origin"));
  p.origin_used = j.at("origin_used").get<bool>();
  p.symmetry_axis = j.at("symmetry_axis").get<bool>();
  p.contact_pivot = j.value("contact_pivot", false);  // absent in results written before it
  p.contact_axis = j.value("contact_axis", false);
  p.frame_axis = j.value("frame_axis", false);
  p.off_face = j.value("off_face", false);
  p.sideways_turn = j.value("sideways_turn", false);
  const auto r = pair_of(j.at("range"));
  p.lo = r[0], p.hi = r[1];
  p.moving_group = j.at("moving_group").get<std::vector<int32_t>>();
  p.base = j.at("base").get<std::vector<int32_t>>();
  const json& c = j.at("confidence");
  p.confidence = {c.at("rotation").get<double>(), c.at("translation").get<double>(), c.at("joint").get<double>(),
                  c.at("moving").get<double>(), c.at("base").get<double>()};
  if (j.contains("trust")) {
    const json& t = j.at("trust");
    p.trust = {t.at("value").get<double>(), t.at("agreement").get<double>(), t.at("margin").get<double>(),
               t.at("fit").get<double>()};
  }
  const json& ci = j.at("chosen_iteration");
  p.chosen_rotation = ci.at("rotation").get<int>();
  p.chosen_translation = ci.at("translation").get<int>();
  p.group = j.at("group").get<std::vector<int32_t>>();
  p.n_valid = j.at("n_valid").get<int>();
  p.n_bins = j.at("n_bins").get<int>();
  p.root = j.at("root").get<bool>();
  p.support = j.value("support", p.root);  // absent in results written before it: every root
  p.sigma = j.at("sigma").get<double>();
  p.part_diag = j.at("part_diag").get<double>();
  p.pose_offset = j.at("pose_offset").get<double>();
  p.gt = gt_from(j.at("gt"));
  if (j.contains("blocked"))
    p.blocked = {j.at("blocked").at("rotation").get<double>(), j.at("blocked").at("translation").get<double>()};
  if (p.type != MotionType::kStatic && !(p.axis.allFinite() && p.axis.norm() > 0))
    throw std::invalid_argument("part " + std::to_string(p.filtered_index) + " moves about an axis of zero length");
  return p;
}

}  // namespace

bool turns_freely(MotionType type, double lo, double hi) {
  // 1e-6: the float range of a checkpoint, written back as double
  return type == MotionType::kRotation && hi - lo >= 2 * kFreeTurn - 1e-6;
}

std::string shape_result_json(const ShapeResult& s) {
  json parts = json::array();
  for (const PartResult& p : s.parts) parts.push_back(part_json(p));
  const json doc = {{"shape_id", s.shape_id},
                    {"category", s.category},
                    {"up_rotation", s.up_rotation},
                    {"frame", "shape frame after pose variation (+Y up); range 0 = this pose"},
                    {"parts", std::move(parts)}};
  return doc.dump(1);
}

ShapeResult parse_shape_result(std::string_view text, const std::string& file) {
  try {
    const json j = json::parse(text);
    ShapeResult s;
    s.shape_id = j.at("shape_id").get<std::string>();
    s.category = j.at("category").get<std::string>();
    s.up_rotation = j.at("up_rotation").get<double>();
    for (const json& p : j.at("parts")) s.parts.push_back(part_from(p));
    return s;
  } catch (const json::exception& e) {
    throw InputError("[pipeline] shape result " + file + " is malformed: " + e.what());
  } catch (const std::invalid_argument& e) {
    throw InputError("[pipeline] shape result " + file + ": " + e.what());
  }
}

}  // namespace ukmd::pipeline
