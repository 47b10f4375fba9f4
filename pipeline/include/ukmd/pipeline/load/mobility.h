// Reading one PartNet-Mobility object folder (METHOD.md §1.1-§1.3):
//   mobility_v2.json   one entry per articulated part, in file order: `joint`, `parts[].id`
//                      (result.json node ids), `jointData.axis{origin,direction}`, `limit`
//   result.json        the PartNet hierarchy; `objs` (mesh names) are collected over the whole
//                      subtree of each id (G2), so ids naming internal nodes work too
//   meta.json          `model_cat`
//   textured_objs/<obj>.obj
// Ground truth (§1.3): hinge -> rotation, slider -> translation, the other known joint strings
// (free, heavy, static, junk, fixed) -> static. Hinge limits are degrees in the file and radians
// here (noLimit -> [-2pi, 2pi]; the reference's floor-mod wrap, G30); slider limits are lengths;
// the newer slider limit form (`rotates`, `rotationLimit`, `noRotationLimit`) is read and a
// screw is treated as a pure slider (G29). Axes are in the OBJ frame (+Y up).
// Errors throw ShapeSkipped (drop_reason.h) with the reason and the file named.
#pragma once

#include <cstdint>
#include <filesystem>
#include <numbers>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/types.h"
#include "ukmd/pipeline/load/drop_reason.h"

namespace ukmd::pipeline {

// A hinge without limits (`noLimit`) is stored with the range [-kFreeTurn, kFreeTurn], a whole
// turn each way; so is a predicted one (resolve.h symmetric_full_turn, shape_result.h turns_freely).
inline constexpr double kFreeTurn = 2 * std::numbers::pi;

using ukmd::MotionType;  // engine/types.h

// Ground truth of one part. Frame: the shape frame the geometry is in (the OBJ frame, moved by
// pose variation and the optional up rotation, which move the GT with it).
struct GroundTruth {
  MotionType type = MotionType::kStatic;
  Vec3d axis = Vec3d::Zero();    // unit direction; zero for static
  Vec3d center = Vec3d::Zero();  // a point on the axis (the pivot); zero for static
  // Range as the released code keeps it (G4): relative to the ORIGINAL rest pose, even after
  // pose variation moved the part. Radians for rotation, length units for translation.
  double min = 0.0, max = 0.0;
  double pose_offset = 0.0;  // s sampled by pose variation (§1.5), 0 when not moved
  // Range rebased to the perturbed pose (corrected, G4): [min - s, max - s].
  double rebased_min() const { return min - pose_offset; }
  double rebased_max() const { return max - pose_offset; }
  bool no_limit = false;       // hinge `noLimit` (range [-kFreeTurn, kFreeTurn])
  bool limit_wrapped = false;  // a hinge limit with |deg| >= 360 was wrapped (G30 quirk)
  bool screw = false;          // slider with `rotates` true (treated as a pure slider)
  bool movable() const { return type != MotionType::kStatic; }
};

// One mobility_v2.json entry.
struct MobilityEntry {
  int32_t id = -1;                // entry `id`
  int32_t parent = -1;            // entry `parent` (-1 for none)
  std::string joint;              // `joint` as written
  std::string name;               // `name`
  std::vector<int32_t> node_ids;  // `parts[].id`, result.json nodes whose subtrees form the part
  GroundTruth gt;                 // parsed, in the OBJ frame, pose_offset 0
};

// Hinge limit in degrees -> radians by the reference's rule: v > 0: (v mod 360); else
// (v mod -360) with floor-mod, in (-360, 0]. `wrapped` (optional) is set when |v| >= 360.
double hinge_limit_radians(double degrees, bool* wrapped = nullptr);

// True when [min, max] contains the rest pose up to 0.01 (§1.3 shape rejection is its negation).
inline bool range_contains_rest(double min, double max) {
  return !((min < -0.01 && max < -0.01) || (min > 0.01 && max > 0.01));
}

// Parses mobility_v2.json text (`file` names it in messages). unknown_as_static maps an
// unknown `joint` string to static instead of throwing kUnknownJointType.
std::vector<MobilityEntry> parse_mobility(std::string_view text, const std::string& file,
                                          bool unknown_as_static = false);

// Parses result.json text: node id -> mesh names over the node's whole subtree, in pre-order.
std::unordered_map<int32_t, std::vector<std::string>> parse_result_objs(std::string_view text, const std::string& file);

// Parses meta.json text, returning `model_cat`.
std::string parse_meta_category(std::string_view text, const std::string& file);

// Reads a whole file; throws ShapeSkipped(kMissingFile) naming it when absent or unreadable.
std::string read_text_file(const std::filesystem::path& path);

// A part as read from disk, before any processing.
struct RawPart {
  int32_t mobility_index = -1;  // position in mobility_v2.json
  MobilityEntry entry;
  std::vector<std::string> objs;  // mesh names (textured_objs/<name>.obj), in load order
  Mesh mesh;                      // merged meshes of `objs`, OBJ frame
};

struct RawShape {
  std::string id;  // folder name
  std::filesystem::path dir;
  std::string category;        // meta.json model_cat
  std::vector<RawPart> parts;  // one per mobility_v2.json entry, file order
};

// Reads the object folder `dir`. Throws ShapeSkipped naming the offending file for a missing or
// malformed JSON file, an id absent from result.json, a missing/bad OBJ, a part without faces
// or with zero area, or an unknown joint type. Reads only; never writes into `dir`.
RawShape read_raw_shape(const std::filesystem::path& dir, bool unknown_joint_as_static = false);

}  // namespace ukmd::pipeline
