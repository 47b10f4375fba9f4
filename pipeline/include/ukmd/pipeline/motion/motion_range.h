// Range of motion, valid targets, bins and confidence from a validation run (METHOD.md
// §6.3, [C resolve.py:resolve_validations]). A target is valid when its error 1000*L_st is
// below 50; the range spans the valid values (by default also the best quarter of the
// targets, and widened as an estimate of the interval they were drawn from: RangeConfig) and
// always contains 0 (the current pose); each valid value goes to its nearest bin marker (0.1
// rad over [-2pi, 2pi) for hinges, 0.04 over [-3, 3) for sliders; the lowest marker on ties),
// and the confidence is 0 when at most two bins are hit, else 2 N_valid + N_bin.
#pragma once

#include <cstddef>
#include <span>

#include "ukmd/pipeline/motion/motion_config.h"

namespace ukmd::pipeline {

struct RangeConfig {
  double valid_error = 50;  // err_st = 1000 L_st threshold [C]
  double lambda_valid = 2;  // k1 [C]
  double lambda_bins = 1;   // k2 [C]
  int min_bins = 3;         // confidence is 0 unless N_bin >= 3 (N_bin > 2) [C]
  // The range also spans the values of the best quarter of the targets by error (the count
  // of the type rule's best quarter, resolve.h best_quarter), valid or not. Why: a category
  // whose parts differ in shape leaves few targets under the valid error (Faucet: 0-6 of
  // 16), and the range of one or none is a point. Not in the code ([C]: false).
  bool best_quarter = true;
  // > 0: the spanned values [q_min, q_max] of n targets widen by extension (q_max - q_min) /
  // (n - 1) at each end (hinges clamped to [-2pi, 2pi]). Why: n values drawn evenly from an
  // interval fall short of its ends by (q_max - q_min) / (n - 1) on average (1 is the
  // unbiased correction), and targets posed across their range leave its ends out; 0.5,
  // since fitting noise already spreads the extremes (on the shared categories the mean
  // error of a hinge's two ends, 1.48 rad without widening, is 1.48 at 0.5 and 1.52 at 1).
  // Not in the code ([C]: 0).
  double extension = 0.5;
};

struct MotionRange {
  double lo = 0, hi = 0;  // [min(0, q_min), max(0, q_max)] (radians or dataset units), widened
  int n_valid = 0, n_bins = 0;
  double confidence = 0;
};

// How many of n validation targets are their best quarter: max(1, (n + 2) / 4), 4 of 16. The
// range (RangeConfig::best_quarter) and the type rule (resolve.h best_quarter) both count so.
size_t best_quarter_count(size_t n);

// `values` and `errors` (err_st = 1000 L_st) have one entry per validation target.
MotionRange motion_range(MotionType type, std::span<const float> values, std::span<const float> errors,
                         const RangeConfig& cfg = {});

// Whether a hinge's validation values (radians, one per target, beside its errors 1000 L_st)
// explain its targets by turning the part's box onto itself (ResolveConfig::
// box_turn_tolerance): at least two valid targets (error below valid_error) turn by a quarter
// or a half turn (| |q| - pi/2 | or | |q| - pi | below `tolerance`), and they are at least
// half of the valid targets that turn by `tolerance` or more. Why: a flat part turned a
// quarter or half turn about a box axis lands on a box of the same or swapped extents, which
// the box deformers absorb, so a wrong axis can match targets that turn about another edge; a
// true hinge's targets sit at any angle. False for tolerance <= 0.
bool box_turns(std::span<const float> values, std::span<const float> errors, double valid_error, double tolerance);

}  // namespace ukmd::pipeline
