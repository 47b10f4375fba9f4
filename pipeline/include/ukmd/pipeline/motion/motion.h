// Motion optimisation of joint groups (METHOD.md §4, §6.1): for a source joint and k
// target joints, find the shared motion (hinge axis and pivot, or slider direction) and the
// per-target value (angle or displacement) that turn the source into each target, with local
// and global alignment and box deformers absorbing the rest (motion_loss.h).
//
//   fit_motion       per group: pre-align the targets (§4.2; hinge options 1 and 2, slider 1),
//                    run every initialisation (§4.8; hinge 3 axes x 5 pivots per option,
//                    slider 2 axes) with Adam (lr 0.008, 800 / 1501 epochs), keep the run with
//                    the smallest E_g = mean_k L_st (first over inits, then options, strict <),
//                    snap its axis (§4.9).
//   validate_motion  axis and pivot fixed, no pre-alignment, per-target values and errors
//                    1000 L_st against up to 16 targets -> range, valid count, bins (§6.1, 6.3).
//
// Optimisation unit: one run = one group x initialisation x pre-align option, optimised on its
// own with the group's mean over k pairs (G18: see MotionConfig::eps_scale to reproduce a
// batch of G groups exactly). Runs are independent and spread over parallel_for, whole runs
// per thread; a single run (fit_motion_run) stays serial: an epoch is too small to split. Nothing
// is random except the coarse-phase point subsets (seeded per joint), so results are
// identical for a seed whatever the thread count.
// The reported loss of a run is the forward value of its last epoch (before the last update,
// G17); the reported parameters are the final ones.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "ukmd/engine/types.h"
#include "ukmd/pipeline/motion/motion_config.h"
#include "ukmd/pipeline/motion/motion_joint.h"
#include "ukmd/pipeline/motion/motion_loss.h"
#include "ukmd/pipeline/motion/motion_prealign.h"
#include "ukmd/pipeline/motion/motion_range.h"

namespace ukmd::pipeline {

// A source joint and its targets, as indices into the joint array.
struct MotionGroup {
  int32_t source = 0;
  std::vector<int32_t> targets;
};

struct MotionFit {
  MotionType type = MotionType::kRotation;
  Vec3f axis = Vec3f::UnitY();          // optimised axis, unit, source world frame
  Vec3f axis_snapped = Vec3f::UnitY();  // after §4.9
  Vec3f pivot = Vec3f::Zero();          // hinge: optimised; slider: the moving OBB centre
  std::vector<float> values;            // q_st per target (radians / dataset units)
  std::vector<float> pair_loss;         // L_st per target (err_st = 1000 L_st)
  std::vector<LossTerms> terms;         // per target
  double group_loss = 0;                // E_g = mean_k L_st
  int init = -1;                        // winning initialisation (motion_inits order)
  int prealign_option = 0;              // 1, 2 (0: none)
  std::vector<PreAlign> prealign;       // per target, of the winning option
  // every run's E_g in (option, init) order; runs pruned by the fast profile hold their
  // coarse-phase loss and are flagged in run_pruned
  std::vector<double> run_loss;
  std::vector<double> run_score;  // what each run was chosen by (MotionConfig::select_pairs)
  std::vector<char> run_pruned;
  int64_t epochs = 0;  // epochs run over all runs of this group
};

// Per-group work counters (for benchmarks and the fast-profile report).
struct MotionStats {
  int64_t pair_epochs = 0;         // full-resolution pair-epochs
  int64_t coarse_pair_epochs = 0;  // coarse-phase pair-epochs
  int64_t prealign_steps = 0;      // pre-alignment optimiser steps (all restarts)
  double prealign_seconds = 0;     // wall time of the targets' pre-alignment (and data set-up)
};

// `joints` every joint referenced by `groups`; each group needs >= 1 target. `cache`
// (optional) holds pre-alignments of these joints from earlier calls and gains this call's.
std::vector<MotionFit> fit_motion(std::span<const MotionJoint> joints, std::span<const MotionGroup> groups,
                                  const MotionConfig& cfg, MotionStats* stats = nullptr,
                                  PreAlignCache* cache = nullptr);

// One run from explicit initial values, no pre-alignment (targets used as given): the building
// block of fit_motion, exposed for tests and benchmarks. Fills values, pair_loss, terms,
// group_loss, axis, pivot (axis_snapped = axis; init = -1).
MotionFit fit_motion_run(const MotionJoint& source, std::span<const MotionJoint* const> targets, const Vec3f& axis0,
                         const Vec3f& pivot0, const MotionConfig& cfg, MotionStats* stats = nullptr);

struct MotionValidation {
  std::vector<float> values;  // q_st per target
  std::vector<float> errors;  // 1000 L_st per target
  // |l_t| per target, shape units: the local translation the joint's motion left unexplained
  // (a slider's along-axis part excluded, as it moves no point)
  std::vector<float> local;
  // 1000 L_rec per target: the two normalised Chamfer terms of the error, without the
  // penalties, whose weights differ between the types (§4.6, §4.7)
  std::vector<float> reconstruction;
  MotionRange range;
};

// `axes`, `pivots` one per group (world frame; the slider pivot is ignored: the OBB centre is
// used). Uses cfg.validation_epochs.
std::vector<MotionValidation> validate_motion(std::span<const MotionJoint> joints, std::span<const MotionGroup> groups,
                                              std::span<const Vec3f> axes, std::span<const Vec3f> pivots,
                                              const MotionConfig& cfg, const RangeConfig& range_cfg = {});

}  // namespace ukmd::pipeline
