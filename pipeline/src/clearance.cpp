// Motion clearance (clearance.h).
#include "ukmd/pipeline/clearance.h"

#include <algorithm>

#include "ukmd/engine/check.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/pipeline/motion_init.h"

namespace ukmd::pipeline {

double blocked_fraction(const TriangleBvh& obstacles, const Points& moving, const Vec3f& dir, float dist) {
  if (moving.rows() == 0) return 0.0;
  const Vec3f d = dir.normalized();
  int64_t blocked = 0;
  for (Eigen::Index i = 0; i < moving.rows(); ++i)
    blocked += obstacles.intersect(moving.row(i).transpose(), d, 0.0f, dist).hit();
  return double(blocked) / double(moving.rows());
}

Mesh joint_obstacles(const Shape& shape, const Joint& joint) {
  std::vector<const Mesh*> parts;
  for (const Part& p : shape.parts)
    if (std::find(joint.mov_part_indices.begin(), joint.mov_part_indices.end(), p.id) == joint.mov_part_indices.end())
      parts.push_back(&p.mesh);
  return merge_meshes(std::span<const Mesh* const>(parts));
}

std::vector<float> slider_axis_blocking(const TriangleBvh& obstacles, const Joint& joint, const ClearanceConfig& cfg) {
  const float dist = float(cfg.sweep * 2.0 * joint.mov_box.z.maxCoeff());
  std::vector<float> out;
  for (const Vec3f& a : axes_by_extent(joint.mov_box))
    out.push_back(float(std::min(blocked_fraction(obstacles, joint.mov_pc, a, dist),
                                 blocked_fraction(obstacles, joint.mov_pc, -a, dist))));
  return out;
}

void measure_clearance(const Dataset& data, std::vector<MotionJoint>& motion, const ClearanceConfig& cfg) {
  UKMD_CHECK_EQ(motion.size(), data.joints.size(), "[pipeline] measure_clearance: one motion joint per joint");
  const EmbreeDevice dev;
  parallel_for(0, int64_t(motion.size()), [&](int64_t i) {
    const Joint& j = data.joints[size_t(i)];
    const TriangleBvh bvh(dev, joint_obstacles(data.shapes[size_t(j.shape_index)], j));
    motion[size_t(i)].axis_blocked = slider_axis_blocking(bvh, j, cfg);
  });
}

}  // namespace ukmd::pipeline
