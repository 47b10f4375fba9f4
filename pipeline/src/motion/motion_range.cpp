#include "ukmd/pipeline/motion/motion_range.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

#include "ukmd/engine/check.h"

namespace ukmd::pipeline {

MotionRange motion_range(MotionType type, std::span<const float> values, std::span<const float> errors,
                         const RangeConfig& cfg) {
  UKMD_CHECK_EQ(values.size(), errors.size(), "[pipeline] motion_range: one error per value");
  const bool hinge = type == MotionType::kRotation;
  // Defaults when nothing is valid: (2pi, -2pi) / (5, -5), so the range collapses to [0, 0].
  double qmin = hinge ? 2 * std::numbers::pi : 5.0, qmax = -qmin;
  // Markers: numpy arange(-2pi, 2pi, 0.1) -> 126, arange(-3, 3, 0.04) -> 150.
  const double start = hinge ? -2 * std::numbers::pi : -3.0, step = hinge ? 0.1 : 0.04;
  const int markers = static_cast<int>(std::ceil(((hinge ? 2 * std::numbers::pi : 3.0) - start) / step));
  MotionRange r;
  std::set<int> bins;
  for (size_t i = 0; i < values.size(); ++i) {
    if (!(errors[i] < cfg.valid_error)) continue;
    const double q = values[i];
    ++r.n_valid;
    qmin = std::min(qmin, q), qmax = std::max(qmax, q);
    int best = 0;
    double best_d = std::abs(q - start);
    for (int m = 1; m < markers; ++m) {  // nearest marker, the first on ties
      const double d = std::abs(q - (start + m * step));
      if (d < best_d) best_d = d, best = m;
    }
    bins.insert(best);
  }
  r.n_bins = static_cast<int>(bins.size());
  r.lo = std::min(0.0, qmin), r.hi = std::max(0.0, qmax);
  r.confidence = r.n_bins >= cfg.min_bins ? cfg.lambda_valid * r.n_valid + cfg.lambda_bins * r.n_bins : 0;
  return r;
}

bool box_turns(std::span<const float> values, std::span<const float> errors, double valid_error, double tolerance) {
  UKMD_CHECK_EQ(values.size(), errors.size(), "[pipeline] box_turns: one error per value");
  if (!(tolerance > 0)) return false;
  constexpr double kPi = std::numbers::pi;
  int turning = 0, quarter_or_half = 0;
  for (size_t i = 0; i < values.size(); ++i) {
    const double q = std::abs(double(values[i]));
    if (!(errors[i] < valid_error) || q < tolerance) continue;
    ++turning;
    quarter_or_half += std::abs(q - kPi / 2) < tolerance || std::abs(q - kPi) < tolerance;
  }
  return quarter_or_half >= 2 && 2 * quarter_or_half >= turning;
}

}  // namespace ukmd::pipeline
