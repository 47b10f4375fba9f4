// The hinge line read from where its part touches the rest of the shape. A part hinged to its
// base touches it along the hinge: the contact points of §2.6 lie on the hinge line. A fitted
// pivot is loosely held (a turn about any parallel line plus a translation gives the same part),
// so a hinge takes the contacts' centroid when they lie along its axis; and a fitted axis that
// crosses a clearly line-like contact set turns the part through its base, so a hinge takes the
// box axis along the contacts instead. Not in the paper or the released code
// (ResolveConfig::contact_pivot_spread, contact_axis_elongation).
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

// The contacts' elongation and main direction: sqrt(l1 / l2) of the two largest eigenvalues of
// the covariance of `P` (#P x 3; 0 below three points or for a point-like set, infinite for
// collinear points), and the unit eigenvector of l1.
struct ContactLine {
  double elongation = 0;
  Vec3f direction = Vec3f::UnitX();
};
ContactLine contact_line(const Points& P);

// The axis of the joint's moving box (joint.mov_box.R column, unit) nearest to the direction of
// its moving contact points, when those form a line (elongation at least `min_elongation`, > 0)
// that `axis` crosses at more than kContactAxisAngle; none otherwise.
inline constexpr double kContactAxisAngle = 60.0;  // degrees
std::optional<Vec3f> contact_axis(const Joint& joint, const Vec3f& axis, double min_elongation);

}  // namespace ukmd::pipeline
