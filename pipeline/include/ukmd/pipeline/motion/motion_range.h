// Range of motion, valid targets, bins and confidence from a validation run (METHOD.md
// §6.3, [C resolve.py:resolve_validations]). A target is valid when its error 1000*L_st is
// below 50; the range spans the valid values and always contains 0 (the current pose); each
// valid value goes to its nearest bin marker (0.1 rad over [-2pi, 2pi) for hinges, 0.04 over
// [-3, 3) for sliders; the lowest marker on ties), and the confidence is 0 when at most two
// bins are hit, else 2 N_valid + N_bin.
#pragma once

#include <span>

#include "ukmd/pipeline/motion/motion_config.h"

namespace ukmd::pipeline {

struct RangeConfig {
  double valid_error = 50;  // err_st = 1000 L_st threshold [C]
  double lambda_valid = 2;  // k1 [C]
  double lambda_bins = 1;   // k2 [C]
  int min_bins = 3;         // confidence is 0 unless N_bin >= 3 (N_bin > 2) [C]
};

struct MotionRange {
  double lo = 0, hi = 0;  // [min(0, q_min), max(0, q_max)] (radians or dataset units)
  int n_valid = 0, n_bins = 0;
  double confidence = 0;
};

// `values` and `errors` (err_st = 1000 L_st) have one entry per validation target.
MotionRange motion_range(MotionType type, std::span<const float> values, std::span<const float> errors,
                         const RangeConfig& cfg = {});

}  // namespace ukmd::pipeline
