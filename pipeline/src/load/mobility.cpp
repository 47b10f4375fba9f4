#include "ukmd/pipeline/load/mobility.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <unordered_set>

#include <nlohmann/json.hpp>

namespace ukmd::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

double hinge_limit_radians(double degrees, bool* wrapped) {
  if (wrapped) *wrapped = std::abs(degrees) >= 360.0;
  // Python: v % 360 for v > 0 (in [0, 360)); v % -360 otherwise, floor-mod, in (-360, 0].
  double r;
  if (degrees > 0) {
    r = degrees - 360.0 * std::floor(degrees / 360.0);
  } else {
    r = degrees - (-360.0) * std::floor(degrees / -360.0);
  }
  return r / 360.0 * 2.0 * std::numbers::pi;
}

namespace {

[[noreturn]] void malformed(const std::string& file, const std::string& what) {
  throw ShapeSkipped(DropReason::kMalformedFile, file + ": " + what);
}

json parse_json(std::string_view text, const std::string& file) {
  try {
    return json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {  // also out_of_range: a number beyond double
    malformed(file, std::string("invalid JSON: ") + e.what());
  }
}

// A JSON number, or a string holding one (the reference applies float() to limits).
double number(const json& j, const std::string& file, const std::string& where) {
  if (j.is_number()) return j.get<double>();
  if (j.is_string()) {
    const std::string s = j.get<std::string>();
    try {
      size_t used = 0;
      const double v = std::stod(s, &used);
      if (used == s.size()) return v;
    } catch (const std::exception&) {}
  }
  malformed(file, where + " is not a number");
}

Vec3d vec3(const json& j, const std::string& file, const std::string& where) {
  if (!j.is_array() || j.size() != 3) malformed(file, where + " is not a 3-vector");
  Vec3d v;
  for (int k = 0; k < 3; ++k) v[k] = number(j[static_cast<size_t>(k)], file, where);
  if (!v.allFinite()) malformed(file, where + " is not finite");
  return v;
}

const json* member(const json& obj, const char* key) {
  auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

bool flag(const json& obj, const char* key, const std::string& file, const std::string& where) {
  const json* v = member(obj, key);
  if (!v || v->is_null()) return false;
  if (v->is_boolean()) return v->get<bool>();
  if (v->is_number()) return v->get<double>() != 0.0;
  malformed(file, where + "." + key + " is not a boolean");
}

// An integer that fits int32: a larger one would wrap (4294967297 read as 1).
int32_t as_int32(const json& v, const std::string& file, const std::string& what) {
  if (!v.is_number_integer()) malformed(file, what + " is not an integer");
  const bool fits = v.is_number_unsigned() ? v.get<uint64_t>() <= uint64_t(INT32_MAX)
                                           : v.get<int64_t>() >= INT32_MIN && v.get<int64_t>() <= INT32_MAX;
  if (!fits) malformed(file, what + " " + v.dump() + " is out of range");
  return v.get<int32_t>();
}

int32_t int_field(const json& obj, const char* key, int32_t fallback, const std::string& file,
                  const std::string& where) {
  const json* v = member(obj, key);
  if (!v) return fallback;
  return as_int32(*v, file, where + "." + key);
}

// hinge, slider and the static kinds that occur in PartNet-Mobility.
constexpr std::array<std::string_view, 5> kStaticJoints = {"free", "heavy", "static", "junk", "fixed"};
bool known_static_joint(const std::string& j) {
  return std::find(kStaticJoints.begin(), kStaticJoints.end(), j) != kStaticJoints.end();
}

}  // namespace

std::vector<MobilityEntry> parse_mobility(std::string_view text, const std::string& file, bool unknown_as_static) {
  const json root = parse_json(text, file);
  if (!root.is_array()) malformed(file, "top level is not a list");
  std::vector<MobilityEntry> out;
  out.reserve(root.size());
  for (size_t i = 0; i < root.size(); ++i) {
    const json& e = root[i];
    const std::string where = "entry " + std::to_string(i);
    if (!e.is_object()) malformed(file, where + " is not an object");
    MobilityEntry m;
    m.id = int_field(e, "id", static_cast<int32_t>(i), file, where);
    m.parent = int_field(e, "parent", -1, file, where);
    if (const json* n = member(e, "name"); n && n->is_string()) m.name = n->get<std::string>();
    const json* jt = member(e, "joint");
    if (!jt || !jt->is_string()) malformed(file, where + " has no string 'joint'");
    m.joint = jt->get<std::string>();
    const json* parts = member(e, "parts");
    if (!parts || !parts->is_array()) malformed(file, where + " has no 'parts' list");
    for (const json& p : *parts) {
      if (!p.is_object() || !member(p, "id") || !p["id"].is_number_integer())
        malformed(file, where + ".parts has an element without an integer 'id'");
      m.node_ids.push_back(as_int32(p["id"], file, where + ".parts id"));
    }

    if (m.joint == "hinge") {
      m.gt.type = MotionType::kRotation;
    } else if (m.joint == "slider") {
      m.gt.type = MotionType::kTranslation;
    } else if (!known_static_joint(m.joint) && !unknown_as_static) {
      throw ShapeSkipped(DropReason::kUnknownJointType,
                         file + ": " + where + " has unknown joint type '" + m.joint + "'");
    }

    if (m.gt.movable()) {
      const json* jd = member(e, "jointData");
      if (!jd || !jd->is_object() || jd->empty()) malformed(file, where + " (" + m.joint + ") has no jointData");
      const json* axis = member(*jd, "axis");
      const json* limit = member(*jd, "limit");
      if (!axis || !axis->is_object() || !member(*axis, "origin") || !member(*axis, "direction"))
        malformed(file, where + ".jointData.axis needs origin and direction");
      if (!limit || !limit->is_object() || !member(*limit, "a") || !member(*limit, "b"))
        malformed(file, where + ".jointData.limit needs a and b");
      m.gt.center = vec3((*axis)["origin"], file, where + ".axis.origin");
      const Vec3d dir = vec3((*axis)["direction"], file, where + ".axis.direction");
      if (!(dir.norm() > 1e-12)) malformed(file, where + ".axis.direction is zero");
      m.gt.axis = dir.normalized();
      const double a = number((*limit)["a"], file, where + ".limit.a");
      const double b = number((*limit)["b"], file, where + ".limit.b");
      if (!std::isfinite(a) || !std::isfinite(b)) malformed(file, where + ".limit is not finite");
      m.gt.no_limit = flag(*limit, "noLimit", file, where + ".limit");
      if (m.gt.type == MotionType::kRotation) {
        if (m.gt.no_limit) {
          m.gt.min = -kFreeTurn;
          m.gt.max = kFreeTurn;
        } else {
          bool wa = false, wb = false;
          const double ra = hinge_limit_radians(a, &wa), rb = hinge_limit_radians(b, &wb);
          m.gt.min = std::min(ra, rb);
          m.gt.max = std::max(ra, rb);
          m.gt.limit_wrapped = wa || wb;
        }
      } else {
        // Slider: lengths as-is; noLimit is ignored by the reference. The newer form adds
        // rotates / rotationLimit / noRotationLimit: a screw, treated as a pure slider (G29).
        m.gt.min = std::min(a, b);
        m.gt.max = std::max(a, b);
        m.gt.screw = flag(*limit, "rotates", file, where + ".limit");
        if (const json* rl = member(*limit, "rotationLimit"); rl && !rl->is_null())
          (void)number(*rl, file, where + ".limit.rotationLimit");  // validated, unused
      }
    }
    out.push_back(std::move(m));
  }
  return out;
}

std::unordered_map<int32_t, std::vector<std::string>> parse_result_objs(std::string_view text,
                                                                        const std::string& file) {
  const json root = parse_json(text, file);
  if (!root.is_array() && !root.is_object()) malformed(file, "top level is not a list");
  std::unordered_map<int32_t, std::vector<std::string>> out;
  // Returns the subtree's objs (own first, then children's, pre-order) and records every id.
  auto walk = [&](auto&& self, const json& node, int depth) -> std::vector<std::string> {
    if (!node.is_object()) malformed(file, "a node is not an object");
    if (depth > 1000) malformed(file, "hierarchy is too deep");
    std::vector<std::string> objs;
    if (const json* o = member(node, "objs")) {
      if (!o->is_array()) malformed(file, "'objs' is not a list");
      for (const json& s : *o) {
        if (!s.is_string()) malformed(file, "'objs' holds a non-string");
        objs.push_back(s.get<std::string>());
      }
    }
    if (const json* ch = member(node, "children")) {
      if (!ch->is_array()) malformed(file, "'children' is not a list");
      for (const json& c : *ch) {
        auto sub = self(self, c, depth + 1);
        objs.insert(objs.end(), sub.begin(), sub.end());
      }
    }
    if (const json* id = member(node, "id")) {
      out.emplace(as_int32(*id, file, "a node 'id'"), objs);  // first occurrence wins
    }
    return objs;
  };
  if (root.is_array()) {
    for (const json& n : root) walk(walk, n, 0);
  } else {
    walk(walk, root, 0);
  }
  return out;
}

std::string parse_meta_category(std::string_view text, const std::string& file) {
  const json root = parse_json(text, file);
  if (!root.is_object()) malformed(file, "top level is not an object");
  const json* c = member(root, "model_cat");
  if (!c || !c->is_string()) malformed(file, "no string 'model_cat'");
  return c->get<std::string>();
}

std::string read_text_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ShapeSkipped(DropReason::kMissingFile, path.string() + ": cannot open");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw ShapeSkipped(DropReason::kMissingFile, path.string() + ": read error");
  return ss.str();
}

RawShape read_raw_shape(const fs::path& dir, bool unknown_joint_as_static) {
  RawShape shape;
  shape.dir = dir;
  shape.id = dir.filename().string();
  const fs::path meta = dir / "meta.json", mob = dir / "mobility_v2.json", res = dir / "result.json";
  shape.category = parse_meta_category(read_text_file(meta), meta.string());
  std::vector<MobilityEntry> entries = parse_mobility(read_text_file(mob), mob.string(), unknown_joint_as_static);
  const auto objs_of = parse_result_objs(read_text_file(res), res.string());
  if (entries.empty()) malformed(mob.string(), "no entries");

  for (size_t i = 0; i < entries.size(); ++i) {
    RawPart part;
    part.mobility_index = static_cast<int32_t>(i);
    std::unordered_set<std::string> seen;
    for (int32_t id : entries[i].node_ids) {
      auto it = objs_of.find(id);
      if (it == objs_of.end())
        malformed(res.string(), "no node with id " + std::to_string(id) + " (named by " + mob.filename().string() +
                                    " entry " + std::to_string(i) + ")");
      for (const std::string& o : it->second)
        if (seen.insert(o).second) part.objs.push_back(o);  // an id may be inside another's subtree
    }
    if (part.objs.empty())
      throw ShapeSkipped(DropReason::kBadMesh,
                         mob.string() + ": entry " + std::to_string(i) + " ('" + entries[i].name + "') has no meshes");
    std::vector<Mesh> meshes;
    meshes.reserve(part.objs.size());
    for (const std::string& o : part.objs) {
      const fs::path obj = dir / "textured_objs" / (o + ".obj");
      std::error_code ec;
      if (!fs::is_regular_file(obj, ec))
        throw ShapeSkipped(DropReason::kMissingFile,
                           obj.string() + ": missing (named by " + res.filename().string() + ")");
      try {
        meshes.push_back(read_obj(obj));
      } catch (const InputError& e) {
        throw ShapeSkipped(DropReason::kBadMesh, e.what());
      }
      if (!meshes.back().V.allFinite())  // the reader rejects these; kept as a second guard
        throw ShapeSkipped(DropReason::kBadMesh, obj.string() + ": non-finite vertex");
      // An empty or unreadable file (random bytes parse to no face) is damage, not a part's
      // geometry: none of the 11334 OBJs of the shared data has no face.
      if (meshes.back().F.rows() == 0) throw ShapeSkipped(DropReason::kBadMesh, obj.string() + ": no faces");
    }
    part.mesh = merge_meshes(std::span<const Mesh>(meshes));
    if (part.mesh.F.rows() == 0 || !(surface_area(part.mesh) > 0.0))
      throw ShapeSkipped(DropReason::kBadMesh, mob.string() + ": entry " + std::to_string(i) + " ('" + entries[i].name +
                                                   "') has no surface (" + std::to_string(part.mesh.F.rows()) +
                                                   " faces)");
    part.entry = std::move(entries[i]);
    shape.parts.push_back(std::move(part));
  }
  return shape;
}

}  // namespace ukmd::pipeline
