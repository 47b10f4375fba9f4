#include "ukmd/pipeline/motion/motion_joint.h"

#include "ukmd/engine/box.h"
#include "ukmd/engine/check.h"

namespace ukmd::pipeline {

MotionJoint make_motion_joint(Points moving, Points base, int contact_count, double contact_step) {
  UKMD_CHECK(moving.rows() > 0, "[pipeline] make_motion_joint: empty moving cloud");
  MotionJoint j;
  j.moving = std::move(moving);
  j.base = std::move(base);
  j.moving_box = min_volume_box(j.moving);
  j.moving_ybox = y_aligned_box(j.moving);
  if (j.base.rows() > 0) {
    j.base_box = y_aligned_box(j.base);
    contact_indices(j.moving, j.base, contact_count, contact_step, j.contact_moving, j.contact_base);
  }
  return j;
}

MotionJoint motion_joint_from(const Joint& src) {
  MotionJoint j;
  j.moving = src.mov_pc;
  j.base = src.base_pc;
  j.moving_box = src.mov_box;
  j.base_box = src.base_box;
  j.moving_ybox = y_aligned_box(src.mov_pc);
  j.contact_moving = src.contact_mov;
  j.contact_base = src.contact_base;
  return j;
}

}  // namespace ukmd::pipeline
