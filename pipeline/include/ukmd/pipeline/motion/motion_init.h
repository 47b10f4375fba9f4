// Initial motions and axis snapping (METHOD.md §4.8, §4.9, §2.4).
//   Initial axes: the three axes of the moving part's Y-aligned box, by descending
//   half-extent (hinges use 3, sliders 2; the paper's minimum-volume box is not what the code
//   uses, G27). Initial pivots: the OBB key points, i.e. the OBB centre followed by the face
//   centres by descending distance (hinges use the first 5). Slider pivot: the OBB centre.
//   Snapping: the optimised axis is replaced by the first of 9 candidate axes (world Y, X, Z;
//   OBB columns; base Y-aligned box columns) with the largest |dot| when that exceeds 0.975,
//   sign included (so a snapped axis can flip; validation re-fits the value with it).
#pragma once

#include <vector>

#include "ukmd/engine/types.h"
#include "ukmd/pipeline/motion/motion_config.h"
#include "ukmd/pipeline/motion/motion_joint.h"

namespace ukmd::pipeline {

struct MotionInit {
  Vec3f axis;   // unit, world frame
  Vec3f pivot;  // world frame (sliders: the OBB centre, never optimised)
};

// Columns of box.R ordered by descending half-extent (stable over column order).
std::vector<Vec3f> axes_by_extent(const Box& box);

// [c, face centres by descending distance to c] (7 points), world frame (§2.4 key points).
std::vector<Vec3f> key_points(const Box& box);

// The directions a slider is held at (MotionConfig::slider_box_axes): the moving OBB's 3 axes by
// descending extent; with `with_ybox` (slider_ybox_axes), the moving Y-aligned box's 3 axes by
// descending extent, then the OBB's that are more than `distinct_degrees`
// (MotionConfig::slider_distinct_degrees) from all of those (3-6). The first of equal losses
// wins a fit (§4.8), so exact ties go to the upright box.
std::vector<Vec3f> slider_held_axes(const MotionJoint& joint, bool with_ybox, double distinct_degrees = 1.0);

// §4.8, in the reference's loop order (axis-major): hinge: axis i, pivot j for i < hinge_axes,
// j < hinge_pivots; slider: axis i < slider_axes with the OBB centre, or with slider_box_axes
// slider_held_axes (each then held fixed, at the OBB centre), with slider_clearance only those
// the part can slide along (MotionConfig::slider_clearance).
std::vector<MotionInit> motion_inits(const MotionJoint& joint, const MotionConfig& cfg);

// motion_inits(joint, cfg).size() without a joint (an upper bound under slider_clearance): the
// work model counts fits with it.
int motion_init_count(const MotionConfig& cfg);

// §4.9. `axis` the optimised axis (any length); returns the snapped unit axis, or axis/|axis|
// when no candidate passes `threshold`.
Vec3f snap_axis(const Vec3f& axis, const MotionJoint& joint, float threshold = 0.975f);

}  // namespace ukmd::pipeline
