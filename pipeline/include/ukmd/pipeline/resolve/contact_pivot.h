// The pivot of a hinge read from where its part touches the rest of the shape. A fitted pivot is
// loosely held (a turn about any parallel line plus a translation gives the same part), while a
// part hinged to its base touches it along the hinge: the contact points of §2.6 lie on the hinge
// line when they lie along the axis. Not in the paper or the released code
// (ResolveConfig::contact_pivot_spread).
#pragma once

#include <optional>

#include "ukmd/engine/types.h"
#include "ukmd/pipeline/load/joint.h"

namespace ukmd::pipeline {

// RMS distance of the points `P` (#P x 3) from the line through their centroid along `axis`
// (any length); 0 for fewer than two points.
double spread_across_axis(const Points& P, const Vec3f& axis);

// The centroid of the joint's moving contact points (joint.mov_pc rows joint.contact_mov), when
// their spread across `axis` is at most `max_spread` times the moving box's diagonal
// (2 |joint.mov_box.z|); none without contacts or when they spread wider.
std::optional<Vec3f> contact_pivot(const Joint& joint, const Vec3f& axis, double max_spread);

}  // namespace ukmd::pipeline
