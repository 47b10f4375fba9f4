// Target pre-alignment about world +Y (METHOD.md §4.2, [C compute_common.py:global_pre_align]):
// each target's clouds move by x -> R_y(phi) x + v (rotation about the world origin) to match
// the fixed source, before the motion fit.
//   option 1  base only: 4 restarts phi0 in {0, pi/2, pi, 3pi/2}, v0 = 0, Adam lr 0.01 for 700
//             steps on CD(B_t', B_s)/|z^b_t|^2; the restart with the smallest final loss wins.
//   option 2  the same restarts on CD(M_t', M_s)/|z^m_t|^2, then a fresh (phi, v) = 0 refined
//             with lr 0.008 for 700 steps on the sum of both; the last step is returned.
// The final loss is the forward value of the last step (before its update), as the reference.
// Pairs and restarts are independent and spread over parallel_for; results do not depend on
// the thread count.
#pragma once

#include <cstdint>
#include <map>
#include <span>
#include <tuple>
#include <vector>

#include "ukmd/engine/types.h"
#include "ukmd/pipeline/motion/motion_config.h"
#include "ukmd/pipeline/motion/motion_joint.h"

namespace ukmd::pipeline {

struct PreAlign {
  float phi = 0;            // radians about +Y (world origin)
  Vec3f v = Vec3f::Zero();  // world translation
  float loss = 0;           // last forward loss of the chosen restart / refinement
  int steps = 0;            // optimiser steps taken in total
};

// The target moved by R_y(phi) x + v: clouds and boxes (R <- R_y R, c <- R_y c + v).
MotionJoint apply_prealign(const MotionJoint& target, const PreAlign& p);

// One result per target, option 1 or 2. The source must have a base for option 1 (the
// moving cloud is used when it has none).
std::vector<PreAlign> prealign_targets(const MotionJoint& source, std::span<const MotionJoint* const> targets,
                                       int option, const PreAlignConfig& cfg);

// Pre-alignments of one collection of joints by (option, source index, target index). A
// result depends only on the two joints, the option and the config, so the stages of a run
// that meet a pair again (both motion types at iteration 0, most pairs in later iterations)
// take it from here with the same bits. An empty cache takes the config of its first call;
// a call with another config bypasses it. Not thread-safe: one caller fills and reads it.
struct PreAlignCache {
  PreAlignConfig cfg;
  std::map<std::tuple<int, int32_t, int32_t>, PreAlign> entries;
};

// prealign_targets for targets[i] = joint target_ids[i], through `cache` (none: all
// computed). The pairs it lacks are computed in one call and added. `steps` (optional) adds
// the optimiser steps of the computed ones.
std::vector<PreAlign> prealign_targets_cached(const MotionJoint& source, int32_t source_id,
                                              std::span<const MotionJoint* const> targets,
                                              std::span<const int32_t> target_ids, int option,
                                              const PreAlignConfig& cfg, PreAlignCache* cache,
                                              int64_t* steps = nullptr);

}  // namespace ukmd::pipeline
