// Motion clearance (clearance.h).
#include "ukmd/pipeline/motion/clearance.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "ukmd/engine/check.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/pipeline/motion/motion_init.h"

namespace ukmd::pipeline {

double blocked_fraction(const TriangleBvh& obstacles, const Points& moving, const Vec3f& dir, float dist) {
  if (moving.rows() == 0) return 0.0;
  const Vec3f d = dir.normalized();
  int64_t blocked = 0;
  for (Eigen::Index i = 0; i < moving.rows(); ++i)
    blocked += obstacles.intersect(moving.row(i).transpose(), d, 0.0f, dist).hit();
  return double(blocked) / double(moving.rows());
}

double motion_blocked_fraction(const TriangleBvh& obstacles, const Points& moving, MotionType type, const Vec3f& axis,
                               const Vec3f& pivot, double amount, int steps) {
  if (moving.rows() == 0 || amount == 0) return 0.0;
  const Vec3f a = axis.normalized();
  if (type == MotionType::kTranslation)
    return blocked_fraction(obstacles, moving, amount > 0 ? a : Vec3f(-a), float(std::abs(amount)));
  const int n = std::max(1, steps);
  const Eigen::Matrix3f R = Eigen::AngleAxisf(float(amount / n), a).toRotationMatrix();
  int64_t blocked = 0;
  for (Eigen::Index i = 0; i < moving.rows(); ++i) {
    Vec3f x = moving.row(i).transpose();
    for (int k = 0; k < n; ++k) {
      const Vec3f y = R * (x - pivot) + pivot;
      const Vec3f d = y - x;
      const float len = d.norm();
      if (len > 0 && obstacles.intersect(x, d / len, 0.0f, len).hit()) {
        ++blocked;
        break;
      }
      x = y;
    }
  }
  return double(blocked) / double(moving.rows());
}

namespace {

// The largest displacement of any sample per unit q: 1 for a slider, the largest distance from
// the axis line for a hinge.
float motion_reach(const Joint& joint, MotionType type, const Vec3f& axis, const Vec3f& pivot) {
  if (type != MotionType::kRotation) return 1;
  const Vec3f a = axis.normalized();
  float reach = 0;
  for (Eigen::Index i = 0; i < joint.mov_pc.rows(); ++i) {
    const Vec3f r = joint.mov_pc.row(i).transpose() - pivot;
    reach = std::max(reach, (r - r.dot(a) * a).norm());
  }
  return reach;
}

}  // namespace

double range_blocked_fraction(const TriangleBvh& obstacles, const Joint& joint, MotionType type, const Vec3f& axis,
                              const Vec3f& pivot, double lo, double hi, const ClearanceConfig& cfg) {
  const float diag = 2.0f * joint.mov_box.z.norm();
  const float reach = motion_reach(joint, type, axis, pivot);
  double best = std::numeric_limits<double>::infinity();
  for (const double q : {lo, hi})
    if (std::abs(q) * reach >= cfg.min_sweep * diag)
      best = std::min(best, motion_blocked_fraction(obstacles, joint.mov_pc, type, axis, pivot, q, cfg.arc_steps));
  return std::isfinite(best) ? best : 0.0;
}

double free_range_end(const TriangleBvh& obstacles, const Joint& joint, MotionType type, const Vec3f& axis,
                      const Vec3f& pivot, double end, double tolerance, const ClearanceConfig& cfg) {
  if (end == 0 || !std::isfinite(end)) return end;
  const auto blocked = [&](double q) {
    return motion_blocked_fraction(obstacles, joint.mov_pc, type, axis, pivot, q, cfg.arc_steps);
  };
  // Samples already in contact at rest (touching or overlapping the base) block at once; they
  // say nothing about where the motion ends. Probe: the move of the farthest sample by 1 % of
  // the moving box's diagonal. An end no longer than the probe is kept: it moves no sample far
  // enough to tell contact at rest from a stop.
  const double probe = std::copysign(0.01 * 2.0 * joint.mov_box.z.norm() / motion_reach(joint, type, axis, pivot), end);
  if (!(std::abs(probe) < std::abs(end))) return end;
  const double base = blocked(probe);
  const auto free = [&](double q) { return blocked(q) - base <= tolerance; };
  if (free(end)) return end;
  double ok = 0, bad = end;  // free(ok), !free(bad)
  for (int i = 0; i < 8; ++i) {
    const double mid = 0.5 * (ok + bad);
    (free(mid) ? ok : bad) = mid;
  }
  return ok;
}

Mesh joint_obstacles(const Shape& shape, const Joint& joint) {
  std::vector<const Mesh*> parts;
  for (const Part& p : shape.parts)
    if (std::find(joint.mov_part_indices.begin(), joint.mov_part_indices.end(), p.id) == joint.mov_part_indices.end())
      parts.push_back(&p.mesh);
  return merge_meshes(std::span<const Mesh* const>(parts));
}

std::vector<float> slider_axis_blocking(const TriangleBvh& obstacles, const Joint& joint,
                                        const std::vector<Vec3f>& axes, const ClearanceConfig& cfg) {
  const float dist = float(cfg.sweep * 2.0 * joint.mov_box.z.maxCoeff());
  std::vector<float> out;
  for (const Vec3f& a : axes)
    out.push_back(float(std::min(blocked_fraction(obstacles, joint.mov_pc, a, dist),
                                 blocked_fraction(obstacles, joint.mov_pc, -a, dist))));
  return out;
}

void measure_clearance(const Dataset& data, std::vector<MotionJoint>& motion, const MotionConfig& slider,
                       const ClearanceConfig& cfg) {
  UKMD_CHECK_EQ(motion.size(), data.joints.size(), "[pipeline] measure_clearance: one motion joint per joint");
  const EmbreeDevice dev;
  parallel_for(0, int64_t(motion.size()), [&](int64_t i) {
    const Joint& j = data.joints[size_t(i)];
    const TriangleBvh bvh(dev, joint_obstacles(data.shapes[size_t(j.shape_index)], j));
    MotionJoint& m = motion[size_t(i)];
    m.axis_blocked =
        slider_axis_blocking(bvh, j, slider_held_axes(m, slider.slider_ybox_axes, slider.slider_distinct_degrees), cfg);
  });
}

}  // namespace ukmd::pipeline
