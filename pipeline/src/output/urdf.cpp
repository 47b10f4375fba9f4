#include "ukmd/pipeline/output/urdf.h"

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
  for (size_t j = 0; j < k.joints.size(); ++j)
    joint_above[static_cast<size_t>(k.joints[j].child)] = static_cast<int32_t>(j);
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
    case KinJointType::kFixed:
      return "fixed";
    case KinJointType::kRevolute:
      return "revolute";
    case KinJointType::kContinuous:
      return "continuous";
    case KinJointType::kPrismatic:
      return "prismatic";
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
  if (m.type == MotionType::kRotation) j.type = m.no_limit ? KinJointType::kContinuous : KinJointType::kRevolute;
  else j.type = KinJointType::kPrismatic;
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
    if (j.parent < 0 || j.parent >= n || j.child < 0 || j.child >= n) bad("joint '" + j.name + "' links out of range");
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

namespace {

void check_files(const Kinematics& k, std::span<const LinkFiles> files) {
  check_kinematics(k);
  if (files.size() != k.links.size())
    bad(std::to_string(files.size()) + " link file sets for " + std::to_string(k.links.size()) + " links");
}

bool has_mass(const MassProperties& m) { return m.mass > 0 && std::isfinite(m.mass) && m.centre.allFinite(); }

}  // namespace

std::string urdf_xml(const Kinematics& k, std::span<const LinkFiles> files) {
  check_files(k, files);
  const std::vector<Vec3d> frame = link_frames(k);
  std::string x = "<?xml version=\"1.0\"?>\n";
  x += "<!-- ukmd export: joint frames at the joint origins (shape frame translated, no rotation);\n"
       "     link meshes are in the shape frame and placed by the origin -F(link). -->\n";
  x += "<robot name=\"" + k.name + "\">\n";
  for (size_t l = 0; l < k.links.size(); ++l) {
    const LinkFiles& lf = files[l];
    const std::string at = "      <origin xyz=\"" + vec(-frame[l]) + "\" rpy=\"0 0 0\"/>\n";
    x += "  <link name=\"" + k.links[l].name + "\">\n";
    if (has_mass(lf.mass)) {
      const Eigen::Matrix3d& I = lf.mass.inertia;
      x += "    <inertial>\n      <origin xyz=\"" + vec(lf.mass.centre - frame[l]) + "\" rpy=\"0 0 0\"/>\n";
      x += "      <mass value=\"" + num(lf.mass.mass) + "\"/>\n";
      x += "      <inertia ixx=\"" + num(I(0, 0)) + "\" ixy=\"" + num(I(0, 1)) + "\" ixz=\"" + num(I(0, 2)) +
           "\" iyy=\"" + num(I(1, 1)) + "\" iyz=\"" + num(I(1, 2)) + "\" izz=\"" + num(I(2, 2)) + "\"/>\n";
      x += "    </inertial>\n";
    }
    if (!lf.visual.empty())
      x += "    <visual>\n" + at + "      <geometry><mesh filename=\"" + lf.visual + "\"/></geometry>\n    </visual>\n";
    for (const std::string& c : lf.collision)
      x += "    <collision>\n" + at + "      <geometry><mesh filename=\"" + c + "\"/></geometry>\n    </collision>\n";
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

namespace {

// MuJoCo refuses a range whose ends are equal (a part whose fitted motion is empty): the upper
// end moves up by the smallest step that makes it larger.
double mjcf_upper(const KinJoint& j) {
  return j.upper > j.lower ? j.upper : j.lower + std::max(1e-9, 1e-12 * std::abs(j.lower));
}

// The <body> of link l and, nested in it, its children's.
void mjcf_body(const Kinematics& k, std::span<const LinkFiles> files, const std::vector<Vec3d>& frame,
               const std::vector<std::vector<size_t>>& joints_below, size_t l, int32_t joint, int depth,
               std::string& x) {
  const std::string ind(static_cast<size_t>(2 * depth), ' ');
  const int32_t parent = joint >= 0 ? k.joints[static_cast<size_t>(joint)].parent : -1;
  const Vec3d pos = parent >= 0 ? Vec3d(frame[l] - frame[static_cast<size_t>(parent)]) : frame[l];
  const LinkFiles& lf = files[l];
  const std::string& name = k.links[l].name;
  x += ind + "<body name=\"" + name + "\" pos=\"" + vec(pos) + "\">\n";
  if (has_mass(lf.mass)) {
    const Eigen::Matrix3d& I = lf.mass.inertia;
    x += ind + "  <inertial pos=\"" + vec(lf.mass.centre - frame[l]) + "\" mass=\"" + num(lf.mass.mass) +
         "\" fullinertia=\"" + num(I(0, 0)) + " " + num(I(1, 1)) + " " + num(I(2, 2)) + " " + num(I(0, 1)) + " " +
         num(I(0, 2)) + " " + num(I(1, 2)) + "\"/>\n";
  }
  if (joint >= 0) {
    const KinJoint& j = k.joints[static_cast<size_t>(joint)];
    if (moving(j.type)) {
      x += ind + "  <joint name=\"" + j.name + "\" type=\"" + (j.type == KinJointType::kPrismatic ? "slide" : "hinge") +
           "\" axis=\"" + vec(j.axis.normalized()) + "\"";
      if (j.type == KinJointType::kContinuous) x += " limited=\"false\"";
      else x += " limited=\"true\" range=\"" + num(j.lower) + " " + num(mjcf_upper(j)) + "\"";
      x += "/>\n";
    }
  }
  const std::string at = " pos=\"" + vec(-frame[l]) + "\"";
  if (!lf.visual.empty()) x += ind + "  <geom class=\"visual\" mesh=\"" + name + "_visual\"" + at + "/>\n";
  for (size_t c = 0; c < lf.collision.size(); ++c)
    x += ind + "  <geom class=\"collision\" mesh=\"" + name + "_c" + std::to_string(c) + "\"" + at + "/>\n";
  for (size_t j : joints_below[l])
    mjcf_body(k, files, frame, joints_below, static_cast<size_t>(k.joints[j].child), static_cast<int32_t>(j), depth + 1,
              x);
  x += ind + "</body>\n";
}

}  // namespace

std::string mjcf_xml(const Kinematics& k, std::span<const LinkFiles> files) {
  check_files(k, files);
  const std::vector<Vec3d> frame = link_frames(k);
  std::vector<std::vector<size_t>> joints_below(k.links.size());
  std::vector<bool> is_child(k.links.size(), false);
  for (size_t j = 0; j < k.joints.size(); ++j) {
    joints_below[static_cast<size_t>(k.joints[j].parent)].push_back(j);
    is_child[static_cast<size_t>(k.joints[j].child)] = true;
  }
  std::string x = "<mujoco model=\"" + k.name + "\">\n";
  x += "  <!-- ukmd export: body frames at the joint origins (shape frame translated, no rotation);\n"
       "       meshes are in the shape frame and placed by the geom pos -F(body). -->\n";
  x += "  <compiler angle=\"radian\"/>\n  <option gravity=\"0 -9.81 0\"/>\n";
  x += "  <default>\n    <default class=\"visual\"><geom type=\"mesh\" contype=\"0\" conaffinity=\"0\" "
       "group=\"1\"/></default>\n"
       "    <default class=\"collision\"><geom type=\"mesh\" group=\"3\"/></default>\n  </default>\n";
  x += "  <asset>\n";
  for (size_t l = 0; l < k.links.size(); ++l) {
    const std::string& name = k.links[l].name;
    if (!files[l].visual.empty()) x += "    <mesh name=\"" + name + "_visual\" file=\"" + files[l].visual + "\"/>\n";
    for (size_t c = 0; c < files[l].collision.size(); ++c)
      x += "    <mesh name=\"" + name + "_c" + std::to_string(c) + "\" file=\"" + files[l].collision[c] + "\"/>\n";
  }
  x += "  </asset>\n  <worldbody>\n";
  for (size_t l = 0; l < k.links.size(); ++l)
    if (!is_child[l]) mjcf_body(k, files, frame, joints_below, l, -1, 2, x);
  x += "  </worldbody>\n";
  if (!k.joints.empty()) {
    x += "  <contact>\n";
    for (const KinJoint& j : k.joints)
      x += "    <exclude body1=\"" + k.links[static_cast<size_t>(j.parent)].name + "\" body2=\"" +
           k.links[static_cast<size_t>(j.child)].name + "\"/>\n";
    x += "  </contact>\n";
  }
  x += "</mujoco>\n";
  return x;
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
