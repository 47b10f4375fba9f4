// Export of a shape's kinematics: URDF (robotics simulators), MJCF (MuJoCo) and
// mobility_v2.json (the PartNet-Mobility schema, readable by our own parse_mobility).
//   Kinematics  links (rigid groups, each one merged mesh) and joints (revolute / continuous /
//               prismatic / fixed) forming a tree: exactly one root link, every other link the
//               child of exactly one joint.
// Frames: everything in a Kinematics is in one shape frame (+Y up). URDF wants each link in its
// own frame, so the writer puts each joint frame at the joint's origin (the hinge pivot; a point
// on a slider's axis) with no rotation, i.e. link L's frame is the shape frame translated by
// F(L) = origin of the joint above L (0 for the root). A joint's <origin xyz> is then
// F(child) - F(parent), its <axis> the shape-frame direction, and each link's visual/collision
// mesh is offset by -F(L), so the geometry stays where it is in the shape frame at rest.
// Units: revolute limits radians, prismatic limits lengths (URDF); the mobility writer converts
// hinge limits to degrees (the dataset's convention).
// Files are written atomically (a temporary beside the target, then a rename).
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/types.h"
#include "ukmd/engine/mass.h"
#include "ukmd/pipeline/load/mobility.h"

namespace ukmd::pipeline {

struct KinLink {
  std::string name;  // unique in the robot, [A-Za-z0-9_.-] (the builders below sanitise to it)
  Mesh mesh;         // merged meshes of the rigid group, shape frame; may be empty (no visual)
};

enum class KinJointType : uint8_t { kFixed, kRevolute, kContinuous, kPrismatic };

struct KinJoint {
  std::string name;  // unique in the robot
  KinJointType type = KinJointType::kFixed;
  int32_t parent = -1, child = -1;  // indices into Kinematics::links
  Vec3d axis = Vec3d::UnitY();      // unit direction, shape frame (ignored for fixed)
  Vec3d origin = Vec3d::Zero();     // hinge pivot / a point on the slider axis, shape frame
  double lower = 0.0, upper = 0.0;  // radians (revolute) or lengths (prismatic)
};

struct Kinematics {
  std::string name;  // robot name; also the stem of the exported files
  std::vector<KinLink> links;
  std::vector<KinJoint> joints;
};

// Throws std::invalid_argument("[urdf] ...") unless `k` is a tree as described above, names are
// non-empty and unique, indices in range, axes non-zero for moving joints, limits ordered and
// everything finite.
void check_kinematics(const Kinematics& k);

// A part and its motion, for building a Kinematics from per-part results.
struct KinPart {
  std::string name;
  Mesh mesh;           // shape frame
  GroundTruth motion;  // type, axis, center (pivot), min/max (radians / lengths), no_limit
};

// The usual shape of a detection result: every static part merged into one root link "base";
// every moving part its own link, child of base through a revolute joint (continuous when
// no_limit), or a prismatic joint. Link and joint names are "<part name>_<index>".
Kinematics star_kinematics(std::string name, std::span<const KinPart> parts);

// The ground-truth kinematic tree of a shape read from disk: one link per mobility entry, with
// the entry's `parent` as the parent link (entries whose parent is missing hang off the first
// root); hinge -> revolute (continuous for noLimit), slider -> prismatic, the rest fixed.
Kinematics kinematics_from_raw_shape(const RawShape& shape);

// What a model file references for one link: its visual mesh, its convex collision pieces
// (relative paths, written as given; empty: none) and its mass properties (shape frame; a
// zero mass writes no <inertial>).
struct LinkFiles {
  std::string visual;
  std::vector<std::string> collision;
  MassProperties mass;
};

// URDF text for `k`, one LinkFiles per link. Each link gets <inertial> (origin at the centre of
// mass, the full tensor in shape-frame axes), its visual mesh and one <collision> per piece.
std::string urdf_xml(const Kinematics& k, std::span<const LinkFiles> files);

// MJCF (MuJoCo) text for `k`: the same tree as nested bodies (body frames as the URDF's link
// frames), hinge / slide joints with their ranges (continuous hinges unlimited, fixed joints
// welded), angles in radians, gravity along -Y (the shape frame is +Y up), visual geoms that do
// not collide (class "visual", group 1), collision geoms (class "collision", group 3), and a
// contact exclusion between every joint's parent and child (they touch along the joint).
std::string mjcf_xml(const Kinematics& k, std::span<const LinkFiles> files);

// mobility_v2.json text for `entries` in the dataset's schema: id, parent, joint, name,
// parts[{id, name, children}], jointData {axis {origin, direction}, limit {a, b, noLimit}}.
// The joint comes from gt.type (hinge / slider); a static entry keeps entry.joint when it is a
// static kind the reader knows (free, heavy, static, junk, fixed) and is written "static"
// otherwise, with empty jointData. Hinge limits go out in degrees (a = min, b = max; noLimit
// writes a = b = 0 and noLimit true), sliders as lengths with the newer form's rotation fields
// (rotates = gt.screw). parse_mobility gives the motions back.
std::string mobility_json(std::span<const MobilityEntry> entries);
// Writes mobility_json(entries) to `path` atomically.
void write_mobility(const std::filesystem::path& path, std::span<const MobilityEntry> entries);

}  // namespace ukmd::pipeline
