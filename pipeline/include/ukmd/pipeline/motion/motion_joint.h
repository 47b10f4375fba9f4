// The input of the motion optimisation: one joint as METHOD.md §2 builds it (moving cloud,
// base cloud, their boxes and the contact multisets), reduced to what §4 reads. A later stage
// fills it from the dataset's Joint; make_motion_joint builds one from two clouds alone, with
// the engine's box fits (§2.4) and the contact rule of §2.6 (contact_indices, joint.h).
// Frames: everything is in the joint's world frame (+Y up, dataset units).
#pragma once

#include <cstdint>
#include <vector>

#include "ukmd/engine/types.h"
#include "ukmd/pipeline/load/joint.h"

namespace ukmd::pipeline {

struct MotionJoint {
  Points moving;    // #M x 3, the moving cloud M (1024 points in the reference)
  Points base;      // #B x 3, the base cloud B; may be empty (no base terms then)
  Box moving_box;   // OBB of M (§2.4 get_bbox): axes ascending in extent
  Box base_box;     // Y-aligned box of B (§2.4 get_yaxis_aligned_bbox)
  Box moving_ybox;  // Y-aligned box of M: its axes are the initial motion axes (§2.4)
  // §2.6 contact multisets: indices into moving / base rows, same length (102), duplicates kept.
  std::vector<int32_t> contact_moving, contact_base;
  // For each held slider direction (motion_init.h slider_held_axes): the share of M that a
  // slide along it (the freer sign) drives through the rest of the shape (clearance.h).
  // Empty: not measured.
  std::vector<float> axis_blocked;
};

// Builds a joint from its clouds: moving_box = min_volume_box(moving), moving_ybox =
// y_aligned_box(moving), base_box = y_aligned_box(base) (zero box when base is empty) and the
// contacts of §2.6: the smallest threshold n*step with >= contact_count pairs (m, b) at
// Euclidean distance < threshold, the first contact_count of them in row-major (m-major) order.
MotionJoint make_motion_joint(Points moving, Points base, int contact_count = 102, double contact_step = 0.002);

// From the dataset's joint (§2): clouds, boxes and contacts as built there; moving_ybox is
// fitted here (y_aligned_box of the moving cloud).
MotionJoint motion_joint_from(const Joint& j);

}  // namespace ukmd::pipeline
