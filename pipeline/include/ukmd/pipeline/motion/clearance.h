// Motion clearance: how much of a moving part would pass through the rest of its shape along a
// candidate motion. Real parts move without passing through their base: a drawer slides out
// along its runners, and sideways, up or down it meets the carcass or the next drawer. The
// reconstruction alone does not see this (a drawer displaced along a perpendicular axis can
// reconstruct targets whose drawers sit elsewhere), so the slider fit uses it to choose among
// the moving part's box axes (MotionConfig::slider_clearance), the type decision can use it to
// reject a hinge or slider whose fitted range would carry the part through its base
// (ResolveConfig::type_blocked_margin), and resolution cuts a reported range back to where the
// part stops (ResolveConfig::range_clearance).
//   blocked fraction  the share of the moving samples x whose path x -> x + d dir meets an
//                     obstacle triangle (a ray cast against the obstacles' BVH)
//   obstacles         every part of the shape outside the joint's moving group
// Shapes: `moving` #M x 3 samples, world (shape) frame; `dir` any non-zero 3-vector.
#pragma once

#include <vector>

#include "ukmd/engine/bvh.h"
#include "ukmd/engine/mesh.h"
#include "ukmd/pipeline/load/dataset.h"
#include "ukmd/pipeline/motion/motion_config.h"
#include "ukmd/pipeline/motion/motion_joint.h"

namespace ukmd::pipeline {

struct ClearanceConfig {
  // Sweep length, as a fraction of the moving box's longest side (full length, 2 z_max): long
  // enough for a drawer to leave its slot, and the same for every candidate axis, so that a
  // short axis is not favoured only because it sweeps less.
  double sweep = 0.5;
  // Range ends that move no sample by this fraction of the moving box's diagonal say nothing
  // about a motion (range_blocked_fraction); a hinge's arc is cut into arc_steps chords.
  double min_sweep = 0.1;
  int arc_steps = 8;
};

// Share of the rows of `moving` whose segment x -> x + dist dir/|dir| hits `obstacles`.
double blocked_fraction(const TriangleBvh& obstacles, const Points& moving, const Vec3f& dir, float dist);

// Share of the rows of `moving` whose path under one motion from q = 0 to q = amount meets
// `obstacles`: a slider moves x to x + amount axis/|axis|; a hinge turns x by amount radians
// about the line through `pivot` along `axis`, each arc cut into `steps` chords.
double motion_blocked_fraction(const TriangleBvh& obstacles, const Points& moving, MotionType type, const Vec3f& axis,
                               const Vec3f& pivot, double amount, int steps);

// A fitted motion's blocked share over its range [lo, hi] (lo <= 0 <= hi): of the two ends
// that move some sample by at least min_sweep box diagonals, the less blocked (a part needs
// one free way from its pose: a door at rest opens one way only); 0 when neither end moves
// it that far.
double range_blocked_fraction(const TriangleBvh& obstacles, const Joint& joint, MotionType type, const Vec3f& axis,
                              const Vec3f& pivot, double lo, double hi, const ClearanceConfig& cfg = {});

// The end of a fitted range the part can reach without passing through its obstacles: `end`
// itself when the motion from 0 to `end` blocks at most `tolerance` of the moving samples
// (motion_blocked_fraction), else a q between 0 and `end` (same sign) that does, found by
// bisection to 1/256 of |end|: the largest one for a slider, whose blocked share grows with
// |q|; a hinge's arcs are cut into a fixed number of chords, so its share grows only nearly
// so. An end that moves no sample by 1 % of the moving box's diagonal, 0, or not finite, stays.
double free_range_end(const TriangleBvh& obstacles, const Joint& joint, MotionType type, const Vec3f& axis,
                      const Vec3f& pivot, double end, double tolerance, const ClearanceConfig& cfg = {});

// The parts of `shape` outside `joint`'s moving group, merged (empty when there are none).
Mesh joint_obstacles(const Shape& shape, const Joint& joint);

// For each of `axes` (unit, world frame): the smaller blocked fraction of its two signs, over a
// slide of cfg.sweep times the joint's longest moving box side.
std::vector<float> slider_axis_blocking(const TriangleBvh& obstacles, const Joint& joint,
                                        const std::vector<Vec3f>& axes, const ClearanceConfig& cfg = {});

// MotionJoint::axis_blocked of every joint, for the slider directions `slider` holds
// (motion_init.h slider_held_axes with its slider_ybox_axes and slider_distinct_degrees, as
// motion_inits reads them): `motion[i]` is data.joints[i]'s (parallel over joints, each
// against its own shape's obstacles).
void measure_clearance(const Dataset& data, std::vector<MotionJoint>& motion, const MotionConfig& slider,
                       const ClearanceConfig& cfg = {});

}  // namespace ukmd::pipeline
