// ShapeResult: what a run says about one shape, the content of <out>/shapes/<id>.json. The run
// writes it, ukmd-eval and ukmd-export read it, all through this one type and its two
// functions. Frame: the shape frame after pose variation (+Y up); a range of 0 is the pose the
// shape was fitted in. Hinge ranges are radians, slider ranges lengths.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "ukmd/engine/types.h"
#include "ukmd/pipeline/load/mobility.h"

namespace ukmd::pipeline {

struct PartResult {
  int32_t mobility_index = -1;  // entry of mobility_v2.json
  int32_t filtered_index = -1;  // part index among the shape's loaded parts
  std::string name;
  MotionType type = MotionType::kStatic;    // the answer (static when §6.5 holds the part still)
  MotionType motion = MotionType::kStatic;  // the motion the joint chose before that decision
  Vec3d axis = Vec3d::Zero();               // unit direction of the chosen motion
  Vec3d origin = Vec3d::Zero();             // pivot (meaningful for a hinge: origin_used)
  bool origin_used = false, symmetry_axis = false;
  bool contact_pivot = false;  // origin from the contacts (resolve.h contact_pivot_spread)
  bool contact_axis = false;   // axis along the contacts (resolve.h contact_axis_elongation)
  bool frame_axis = false;     // axis moved onto a frame axis (resolve.h frame_axis_degrees)
  bool off_face = false;       // a hinge, as its slider left its face (resolve.h flat_slider_ratio)
  bool sideways_turn = false;  // a hinge, as its symmetric part slid sideways (resolve.h symmetric_slider_turns)
  double lo = 0, hi = 0;       // range of motion about/along `axis`
  std::vector<int32_t> moving_group, base;  // mobility indices of the moving parts and the base
  struct {
    double rotation = 0, translation = 0, joint = 0, moving = 0, base = 0;
  } confidence;
  std::optional<std::array<double, 4>> trust;         // value, agreement, margin, fit (resolve.h JointTrust)
  int chosen_rotation = -1, chosen_translation = -1;  // iteration of each type's annotation
  std::vector<int32_t> group;                         // [source, targets...] joints of the chosen fit
  int n_valid = 0, n_bins = 0;
  bool root = false;
  bool support = false;  // a root that carries the shape (resolve.h support_footprint)
  double sigma = 0, part_diag = 0, pose_offset = 0;
  struct GroundTruthResult {
    MotionType type = MotionType::kStatic;
    Vec3d axis = Vec3d::Zero(), origin = Vec3d::Zero();
    double lo = 0, hi = 0, rebased_lo = 0, rebased_hi = 0;
  };
  GroundTruthResult gt;
  std::optional<std::array<double, 2>> blocked;  // rotation, translation (when measured)
  double trust_value() const { return trust ? (*trust)[0] : 0.0; }
};

struct ShapeResult {
  std::string shape_id, category;
  double up_rotation = 0;
  std::vector<PartResult> parts;
};

// Whether a range of `type` spans two whole turns, [-2pi, 2pi] or a shift of it: a hinge
// without limits (how mobility.h stores one; resolve gives one to a part turning about its
// symmetry axis), exported as a continuous joint.
bool turns_freely(MotionType type, double lo, double hi);

std::string shape_result_json(const ShapeResult& s);
// Throws InputError naming `file` for text that is not a shape result: bad JSON, a missing key,
// a value of the wrong kind, an unknown type name, or a moving part whose axis is not a finite
// vector of non-zero length.
ShapeResult parse_shape_result(std::string_view text, const std::string& file);

}  // namespace ukmd::pipeline
