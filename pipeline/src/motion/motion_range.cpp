#include "ukmd/pipeline/motion/motion_range.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <set>
#include <vector>

#include "ukmd/engine/check.h"

namespace ukmd::pipeline {

namespace {

// Whether target i counts towards the range: valid, or (RangeConfig::best_quarter) among the
// best quarter of the targets by error, the earliest on ties.
std::vector<bool> range_targets(std::span<const float> errors, const RangeConfig& cfg) {
  std::vector<bool> in(errors.size());
  for (size_t i = 0; i < errors.size(); ++i) in[i] = errors[i] < cfg.valid_error;
  if (!cfg.best_quarter || errors.empty()) return in;
  std::vector<size_t> order(errors.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {  // by error, NaN last
    return std::isnan(errors[b]) ? !std::isnan(errors[a]) : errors[a] < errors[b];
  });
  const size_t n = best_quarter_count(errors.size());
  for (size_t k = 0; k < n; ++k)
    if (!std::isnan(errors[order[k]])) in[order[k]] = true;
  return in;
}

}  // namespace

size_t best_quarter_count(size_t n) { return std::max<size_t>(1, (n + 2) / 4); }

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
  const std::vector<bool> spanned = range_targets(errors, cfg);
  int n_spanned = 0;
  for (size_t i = 0; i < values.size(); ++i) {
    const double q = values[i];
    if (spanned[i]) ++n_spanned, qmin = std::min(qmin, q), qmax = std::max(qmax, q);
    if (!(errors[i] < cfg.valid_error)) continue;
    ++r.n_valid;
    int best = 0;
    double best_d = std::abs(q - start);
    for (int m = 1; m < markers; ++m) {  // nearest marker, the first on ties
      const double d = std::abs(q - (start + m * step));
      if (d < best_d) best_d = d, best = m;
    }
    bins.insert(best);
  }
  if (cfg.extension > 0 && n_spanned >= 2) {
    const double w = cfg.extension * (qmax - qmin) / (n_spanned - 1);
    qmin -= w, qmax += w;
    if (hinge) qmin = std::max(qmin, -2 * std::numbers::pi), qmax = std::min(qmax, 2 * std::numbers::pi);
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
