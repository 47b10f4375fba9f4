#include "ukmd/pipeline/urdf.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <stdexcept>
#include <system_error>
#include <unordered_map>
#include <unordered_set>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "ukmd/engine/file.h"

namespace ukmd::pipeline {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("[urdf] " + what); }

bool valid_name(const std::string& s) {
  if (s.empty()) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
           c == '.';
  });
}

std::string sanitise(const std::string& s) {
  std::string out = s.empty() ? std::string("part") : s;
  for (char& c : out)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
          c == '.'))
      c = '_';
  return out;
}

bool moving(KinJointType t) { return t != KinJointType::kFixed; }

// Shortest round-trip decimal form ("{}" in fmt), independent of the locale.
std::string num(double v) { return fmt::format("{}", v == 0.0 ? 0.0 : v); }  // no "-0"
std::string vec(const Vec3d& v) { return num(v.x()) + " " + num(v.y()) + " " + num(v.z()); }

// F(L) for every link: the origin of the moving joint above L (a fixed joint passes its
// parent's frame on). Requires a checked tree.
std::vector<Vec3d> link_frames(const Kinematics& k) {
  std::vector<int32_t> joint_above(k.links.size(), -1);
  for (size_t j = 0; j < k.joints.size(); ++j) joint_above[static_cast<size_t>(k.joints[j].child)] = static_cast<int32_t>(j);
  std::vector<Vec3d> frame(k.links.size(), Vec3d::Zero());
  std::vector<bool> done(k.links.size(), false);
  auto resolve = [&](auto&& self, size_t l) -> Vec3d {
    if (done[l]) return frame[l];
    const int32_t j = joint_above[l];
    if (j >= 0) {
      const KinJoint& jt = k.joints[static_cast<size_t>(j)];
      frame[l] = moving(jt.type) ? jt.origin : self(self, static_cast<size_t>(jt.parent));
    }
    done[l] = true;
    return frame[l];
  };
  for (size_t l = 0; l < k.links.size(); ++l) resolve(resolve, l);
  return frame;
}

const char* type_name(KinJointType t) {
  switch (t) {
    case KinJointType::kFixed: return "fixed";
    case KinJointType::kRevolute: return "revolute";
    case KinJointType::kContinuous: return "continuous";
    case KinJointType::kPrismatic: return "prismatic";
  }
  return "?";
}

// Nominal actuation bounds: URDF requires effort and velocity on limited joints; the shapes carry
// no dynamics, so these only make the file loadable.
constexpr double kEffort = 100.0, kVelocity = 1.0;

KinJoint joint_for(const GroundTruth& m, std::string name, int32_t parent, int32_t child) {
  KinJoint j;
  j.name = std::move(name);
  j.parent = parent;
  j.child = child;
  if (m.type == MotionType::kStatic) return j;
  j.axis = m.axis;
  j.origin = m.center;
  j.lower = m.min;
  j.upper = m.max;
  if (m.type == MotionType::kRotation)
    j.type = m.no_limit ? KinJointType::kContinuous : KinJointType::kRevolute;
  else
    j.type = KinJointType::kPrismatic;
  return j;
}

}  // namespace


void check_kinematics(const Kinematics& k) {
  if (!valid_name(k.name)) bad("robot name '" + k.name + "' must be non-empty [A-Za-z0-9_.-]");
  if (k.links.empty()) bad("robot '" + k.name + "' has no links");
  std::unordered_set<std::string> names;
  for (const KinLink& l : k.links) {
    if (!valid_name(l.name)) bad("link name '" + l.name + "' must be non-empty [A-Za-z0-9_.-]");
    if (!names.insert(l.name).second) bad("duplicate link name '" + l.name + "'");
    if (l.mesh.F.rows() > 0) check_mesh(l.mesh, "[urdf]");
  }
  names.clear();
  const int32_t n = static_cast<int32_t>(k.links.size());
  std::vector<int32_t> parent_of(k.links.size(), -1);
  for (const KinJoint& j : k.joints) {
    if (!valid_name(j.name)) bad("joint name '" + j.name + "' must be non-empty [A-Za-z0-9_.-]");
    if (!names.insert(j.name).second) bad("duplicate joint name '" + j.name + "'");
    if (j.parent < 0 || j.parent >= n || j.child < 0 || j.child >= n)
      bad("joint '" + j.name + "' links out of range");
    if (j.parent == j.child) bad("joint '" + j.name + "' connects a link to itself");
    if (parent_of[static_cast<size_t>(j.child)] >= 0)
      bad("link '" + k.links[static_cast<size_t>(j.child)].name + "' is the child of two joints");
    parent_of[static_cast<size_t>(j.child)] = j.parent;
    if (!j.origin.allFinite() || !j.axis.allFinite()) bad("joint '" + j.name + "' is not finite");
    if (moving(j.type) && !(j.axis.norm() > 1e-12)) bad("joint '" + j.name + "' has a zero axis");
    if (j.type == KinJointType::kRevolute || j.type == KinJointType::kPrismatic) {
      if (!std::isfinite(j.lower) || !std::isfinite(j.upper) || j.lower > j.upper)
        bad("joint '" + j.name + "' limits [" + num(j.lower) + ", " + num(j.upper) + "] are not ordered");
    }
  }
  int roots = 0;
  for (int32_t l = 0; l < n; ++l) roots += parent_of[static_cast<size_t>(l)] < 0;
  if (roots != 1) bad("robot '" + k.name + "' has " + std::to_string(roots) + " root links (need 1)");
  // With one root and one parent per other link, a cycle is the only way to miss the root.
  for (int32_t l = 0; l < n; ++l) {
    int32_t p = l, steps = 0;
    while (parent_of[static_cast<size_t>(p)] >= 0) {
      p = parent_of[static_cast<size_t>(p)];
      if (++steps > n) bad("link '" + k.links[static_cast<size_t>(l)].name + "' is on a cycle");
    }
  }
}

Kinematics star_kinematics(std::string name, std::span<const KinPart> parts) {
  Kinematics k;
  k.name = sanitise(name);
  k.links.push_back({"base", {}});
  std::vector<const Mesh*> statics;
  for (size_t i = 0; i < parts.size(); ++i) {
    const KinPart& p = parts[i];
    if (!p.motion.movable()) {
      statics.push_back(&p.mesh);
      continue;
    }
    const std::string n = sanitise(p.name) + "_" + std::to_string(i);
    k.links.push_back({n, p.mesh});
    k.joints.push_back(joint_for(p.motion, "joint_" + n, 0, static_cast<int32_t>(k.links.size() - 1)));
  }
  k.links[0].mesh = merge_meshes(std::span<const Mesh* const>(statics));
  check_kinematics(k);
  return k;
}

Kinematics kinematics_from_raw_shape(const RawShape& shape) {
  Kinematics k;
  k.name = sanitise(shape.id);
  std::unordered_map<int32_t, int32_t> link_of_entry;
  for (size_t i = 0; i < shape.parts.size(); ++i) {
    const RawPart& p = shape.parts[i];
    k.links.push_back({sanitise(p.entry.name) + "_" + std::to_string(i), p.mesh});
    link_of_entry.emplace(p.entry.id, static_cast<int32_t>(i));
  }
  int32_t root = -1;
  for (size_t i = 0; i < shape.parts.size(); ++i)
    if (!link_of_entry.contains(shape.parts[i].entry.parent)) {
      root = static_cast<int32_t>(i);
      break;
    }
  if (root < 0) bad("shape '" + shape.id + "': every mobility entry has a parent (a cycle)");
  for (size_t i = 0; i < shape.parts.size(); ++i) {
    if (static_cast<int32_t>(i) == root) continue;
    const RawPart& p = shape.parts[i];
    auto it = link_of_entry.find(p.entry.parent);
    const int32_t parent = it == link_of_entry.end() ? root : it->second;
    k.joints.push_back(joint_for(p.entry.gt, "joint_" + k.links[i].name, parent, static_cast<int32_t>(i)));
  }
  check_kinematics(k);
  return k;
}

std::string urdf_xml(const Kinematics& k, std::span<const std::string> mesh_files) {
  check_kinematics(k);
  if (mesh_files.size() != k.links.size())
    bad(std::to_string(mesh_files.size()) + " mesh files for " + std::to_string(k.links.size()) + " links");
  const std::vector<Vec3d> frame = link_frames(k);
  std::string x = "<?xml version=\"1.0\"?>\n";
  x += "<!-- ukmd export: joint frames at the joint origins (shape frame translated, no rotation);\n"
       "     link meshes are in the shape frame and placed by the visual origin -F(link). -->\n";
  x += "<robot name=\"" + k.name + "\">\n";
  for (size_t l = 0; l < k.links.size(); ++l) {
    x += "  <link name=\"" + k.links[l].name + "\">\n";
    if (!mesh_files[l].empty() && k.links[l].mesh.F.rows() > 0) {
      for (const char* tag : {"visual", "collision"}) {
        x += std::string("    <") + tag + ">\n";
        x += "      <origin xyz=\"" + vec(-frame[l]) + "\" rpy=\"0 0 0\"/>\n";
        x += "      <geometry><mesh filename=\"" + mesh_files[l] + "\"/></geometry>\n";
        x += std::string("    </") + tag + ">\n";
      }
    }
    x += "  </link>\n";
  }
  for (const KinJoint& j : k.joints) {
    const size_t p = static_cast<size_t>(j.parent), c = static_cast<size_t>(j.child);
    x += "  <joint name=\"" + j.name + "\" type=\"" + type_name(j.type) + "\">\n";
    x += "    <parent link=\"" + k.links[p].name + "\"/>\n";
    x += "    <child link=\"" + k.links[c].name + "\"/>\n";
    x += "    <origin xyz=\"" + vec(frame[c] - frame[p]) + "\" rpy=\"0 0 0\"/>\n";
    if (moving(j.type)) x += "    <axis xyz=\"" + vec(j.axis.normalized()) + "\"/>\n";
    if (j.type == KinJointType::kRevolute || j.type == KinJointType::kPrismatic)
      x += "    <limit lower=\"" + num(j.lower) + "\" upper=\"" + num(j.upper) + "\" effort=\"" + num(kEffort) +
           "\" velocity=\"" + num(kVelocity) + "\"/>\n";
    x += "  </joint>\n";
  }
  x += "</robot>\n";
  return x;
}

std::vector<fs::path> write_urdf(const fs::path& dir, const Kinematics& k) {
  check_kinematics(k);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw std::runtime_error("[export] cannot create " + dir.string() + ": " + ec.message());
  std::vector<std::string> files(k.links.size());
  std::vector<fs::path> written = {dir / (k.name + ".urdf")};
  for (size_t l = 0; l < k.links.size(); ++l) {
    if (k.links[l].mesh.F.rows() == 0) continue;
    files[l] = k.name + "_" + k.links[l].name + ".obj";
    const fs::path obj = dir / files[l];
    fs::path tmp = obj;
    tmp += ".tmp";
    write_obj(tmp, k.links[l].mesh);
    fs::rename(tmp, obj, ec);
    if (ec) {
      fs::remove(tmp, ec);
      throw std::runtime_error("[export] cannot rename " + tmp.string() + " to " + obj.string());
    }
    written.push_back(obj);
  }
  // The URDF last: a reader that finds it finds its meshes too.
  write_file_durable(written[0], urdf_xml(k, files));
  return written;
}

std::string mobility_json(std::span<const MobilityEntry> entries) {
  using ojson = nlohmann::ordered_json;  // keys in the dataset's order
  constexpr std::string_view kStaticKinds[] = {"free", "heavy", "static", "junk", "fixed"};
  ojson root = ojson::array();
  for (const MobilityEntry& e : entries) {
    const GroundTruth& g = e.gt;
    ojson j;
    j["id"] = e.id;
    j["parent"] = e.parent;
    std::string joint = "static";
    if (g.type == MotionType::kRotation) {
      joint = "hinge";
    } else if (g.type == MotionType::kTranslation) {
      joint = "slider";
    } else if (std::find(std::begin(kStaticKinds), std::end(kStaticKinds), e.joint) != std::end(kStaticKinds)) {
      joint = e.joint;
    }
    j["joint"] = joint;
    j["name"] = e.name;
    ojson parts = ojson::array();
    for (int32_t id : e.node_ids) parts.push_back({{"id", id}, {"name", e.name}, {"children", ojson::array()}});
    j["parts"] = parts;
    ojson data = ojson::object();
    if (g.movable()) {
      if (!g.axis.allFinite() || !(g.axis.norm() > 1e-12) || !g.center.allFinite())
        bad("mobility entry " + std::to_string(e.id) + " has no finite axis");
      const Vec3d d = g.axis.normalized();
      data["axis"] = {{"origin", {g.center.x(), g.center.y(), g.center.z()}}, {"direction", {d.x(), d.y(), d.z()}}};
      ojson limit;
      if (g.type == MotionType::kRotation) {
        const double to_deg = 180.0 / std::numbers::pi;
        limit["a"] = g.no_limit ? 0.0 : g.min * to_deg;
        limit["b"] = g.no_limit ? 0.0 : g.max * to_deg;
        limit["noLimit"] = g.no_limit;
      } else {
        limit["a"] = g.min;
        limit["b"] = g.max;
        limit["noLimit"] = false;
        limit["rotates"] = g.screw;
        limit["noRotationLimit"] = false;
        limit["rotationLimit"] = 0;
      }
      data["limit"] = limit;
    }
    j["jointData"] = data;
    root.push_back(std::move(j));
  }
  return root.dump();
}

void write_mobility(const fs::path& path, std::span<const MobilityEntry> entries) {
  write_file_durable(path, mobility_json(entries));
}

}  // namespace ukmd::pipeline
