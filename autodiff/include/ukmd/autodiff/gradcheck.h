// Gradient checking: compares the tape's reverse-mode gradient with central differences,
// both in double. The checked function may return any shape; it is reduced to the scalar
// L = sum_i w_i y_i with fixed random weights w, so every output element is exercised.
//
// Error per coordinate: |analytic - numeric| / max(|analytic|, |numeric|, floor).
// Kinks (abs at 0, relu, max, argmin ties) are detected, not guessed: when the forward and
// backward one-sided differences disagree by more than kink_tol (relative), the coordinate
// sits on a non-smooth point and is skipped, and the skip is counted.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "ukmd/autodiff/tape.h"

namespace ukmd::ad {

struct GradCheckOptions {
  double eps = 1e-6;       // central-difference step
  double tol = 1e-6;       // largest accepted error
  double floor = 1e-4;     // denominator floor for near-zero gradients
  double kink_tol = 1e-3;  // one-sided difference disagreement that marks a kink
  int max_checked = 48;    // coordinates per input; a seeded random subset beyond this
  uint64_t seed = 1;
};

struct GradInput {
  Shape shape;
  std::vector<double> value;
  bool needs_grad = true;  // false: a constant input (checks pruning paths)
};

struct GradCheckResult {
  bool ok = true;
  double max_error = 0;
  int checked = 0, skipped = 0;
  std::string message;           // the worst coordinate, or what failed
  std::vector<std::string> ops;  // the ops the function recorded
};

using GradFunction = std::function<Var<double>(Tape<double>&, std::span<const Var<double>>)>;

GradCheckResult grad_check(const GradFunction& f, const std::vector<GradInput>& inputs,
                           const GradCheckOptions& opt = {});

}  // namespace ukmd::ad
