// §6.2 - §6.5 resolution (resolve.h).
#include "ukmd/pipeline/resolve/resolve.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "ukmd/engine/box.h"
#include "ukmd/pipeline/load/pose.h"
#include "ukmd/pipeline/output/evaluate.h"

namespace ukmd::pipeline {

namespace {
// The mean of the n smallest of e (1 <= n <= e.size()).
double mean_of_smallest(std::vector<double> e, size_t n) {
  std::partial_sort(e.begin(), e.begin() + std::ptrdiff_t(n), e.end());
  double s = 0;
  for (size_t i = 0; i < n; ++i) s += e[i];
  return s / double(n);
}

// Lower is better. The validation errors cover the same cluster members in every iteration;
// the better half ignores members that no motion of this type explains.
double iteration_score(const TypeAnnotation& a, IterationChoice how) {
  if (how == IterationChoice::kGroupLoss || a.errors.empty()) return a.group_loss;
  return mean_of_smallest(std::vector<double>(a.errors.begin(), a.errors.end()), (a.errors.size() + 1) / 2);
}

// Whether a hinge annotation's validation is a box-turn fit at cfg's valid error and tolerance.
bool box_turn_fit(const TypeAnnotation& a, const ResolveConfig& cfg) {
  return box_turns(a.values, a.errors, cfg.range.valid_error, cfg.box_turn_tolerance);
}
}  // namespace

TypePrior type_prior(const MotionWeights& w, double type_local_weight) {
  return {w.small, w.small_tau, type_local_weight < 0 ? 0.0 : w.local - type_local_weight};
}

double best_quarter(const TypeAnnotation& a, const TypePrior& prior) {
  if (a.errors.empty()) return 1000.0 * a.group_loss;
  std::vector<double> e(a.errors.size());
  const bool local = prior.local != 0 && a.local.size() == e.size();
  for (size_t i = 0; i < e.size(); ++i)
    e[i] = a.errors[i] - 1000.0 * prior.weight * std::max(0.0, prior.tau - std::abs(double(a.values[i]))) -
           (local ? 1000.0 * prior.local * double(a.local[i]) : 0.0);
  return mean_of_smallest(std::move(e), best_quarter_count(e.size()));
}

JointTrust joint_trust(std::span<const TypeAnnotation> rotation_iterations,
                       std::span<const TypeAnnotation> translation_iterations, const JointDecision& d,
                       bool symmetry_axis, const TypePrior& rotation_prior, const TypePrior& translation_prior,
                       const ResolveConfig& cfg) {
  JointTrust t;
  const bool rot = d.type == MotionType::kRotation;
  const auto iters = rot ? rotation_iterations : translation_iterations;
  const TypeAnnotation& c = d.chosen();
  int agree = 0;
  for (const TypeAnnotation& a : iters)
    agree += axis_error_deg(a.axis.cast<double>(), c.axis.cast<double>()) <= 10.0 && !(rot && box_turn_fit(a, cfg));
  t.agreement = symmetry_axis ? 1.0 : iters.empty() ? 0.0 : double(agree) / double(iters.size());
  const double qr = std::max(best_quarter(*d.rotation, rotation_prior), 0.1);
  const double qt = std::max(best_quarter(*d.translation, translation_prior), 0.1);
  t.margin = std::min(1.0, std::abs(std::log(qr / qt)) / std::log(2.0));
  t.fit = std::exp(-(rot ? qr : qt) / cfg.trust_fit_scale);
  t.value = t.agreement * (0.5 + 0.5 * t.margin) * t.fit;
  return t;
}

const TypeAnnotation& choose_iteration(std::span<const TypeAnnotation> per_iteration, int first, IterationChoice how,
                                       const std::vector<bool>& passed_over) {
  if (per_iteration.empty()) throw std::logic_error("[pipeline] choose_iteration: no annotation");
  if (first >= int(per_iteration.size())) first = 0;
  auto over = [&](size_t i) { return i < passed_over.size() && passed_over[i]; };
  bool all_over = true;
  for (size_t i = size_t(first); i < per_iteration.size(); ++i) all_over = all_over && over(i);
  size_t best = per_iteration.size();
  double best_score = 0;
  for (size_t i = size_t(first); i < per_iteration.size(); ++i) {
    if (over(i) && !all_over) continue;
    const double sc = iteration_score(per_iteration[i], how);
    if (best == per_iteration.size() || sc < best_score) best = i, best_score = sc;
  }
  return per_iteration[best];
}

JointDecision choose_type(const TypeAnnotation& rotation, const TypeAnnotation& translation, const ResolveConfig& cfg,
                          const TypePrior& rotation_prior, const TypePrior& translation_prior) {
  JointDecision d;
  d.rotation = &rotation;
  d.translation = &translation;
  const double cr = rotation.range.confidence, ct = translation.range.confidence;
  bool rot = cr >= ct;  // TypeChoice::kConfidence
  auto below = [&](const TypeAnnotation& a) {
    return std::count_if(a.errors.begin(), a.errors.end(), [&](float e) { return e < cfg.type_valid_error; });
  };
  switch (cfg.type_choice) {
    case TypeChoice::kConfidence:
      break;
    case TypeChoice::kStrictConfidence: {
      RangeConfig strict = cfg.range;
      strict.valid_error = cfg.type_valid_error;
      const double sr = motion_range(MotionType::kRotation, rotation.values, rotation.errors, strict).confidence;
      const double st =
          motion_range(MotionType::kTranslation, translation.values, translation.errors, strict).confidence;
      if (sr > 0 || st > 0) rot = sr >= st;
      break;
    }
    case TypeChoice::kStrictCount:
      rot = below(rotation) >= below(translation);
      break;
    case TypeChoice::kBestQuarter:
      rot = best_quarter(rotation, {}) <= best_quarter(translation, {});
      break;
    case TypeChoice::kBestQuarterAdjusted:
      rot = best_quarter(rotation, rotation_prior) <= best_quarter(translation, translation_prior);
      break;
  }
  d.type = rot ? MotionType::kRotation : MotionType::kTranslation;
  d.confidence = std::max(cr, ct);
  return d;
}

JointDecision choose_joint(std::span<const TypeAnnotation> rotation_iterations,
                           std::span<const TypeAnnotation> translation_iterations, const ResolveConfig& cfg,
                           const TypePrior& rotation_prior, const TypePrior& translation_prior) {
  const int first = cfg.first_iteration;
  const TypeAnnotation& r = choose_iteration(rotation_iterations, first, cfg.iteration_choice);
  const TypeAnnotation& t = choose_iteration(translation_iterations, first, cfg.iteration_choice);
  JointDecision d = choose_type(r, t, cfg, rotation_prior, translation_prior);
  std::vector<bool> turns;
  for (const TypeAnnotation& a : rotation_iterations) turns.push_back(box_turn_fit(a, cfg));
  d.rotation = &choose_iteration(rotation_iterations, first, cfg.iteration_choice, turns);
  return d;
}

bool prefer_unblocked(JointDecision& d, double blocked_rotation, double blocked_translation, double margin) {
  if (!(margin > 0)) return false;
  const bool rot = d.type == MotionType::kRotation;
  const double mine = rot ? blocked_rotation : blocked_translation,
               other = rot ? blocked_translation : blocked_rotation;
  if (mine - other < margin) return false;
  d.type = rot ? MotionType::kTranslation : MotionType::kRotation;
  return true;
}

Vec3f nearest_axis_within(const Vec3f& axis, std::span<const Vec3d> axes, double max_degrees) {
  if (!(max_degrees > 0)) return axis;
  const Vec3d a = axis.cast<double>().normalized();
  const double cos_max = std::cos(max_degrees * std::numbers::pi / 180.0);
  for (const Vec3d& f : axes) {
    const double d = a.dot(f);
    if (std::abs(d) >= cos_max) return (d < 0 ? -f : f).cast<float>();
  }
  return axis;
}

bool slides_off_face(const Vec3f& axis, double lo, double hi, const Box& box, double ratio) {
  if (!(ratio > 0)) return false;
  std::array<int, 3> k = {0, 1, 2};
  std::sort(k.begin(), k.end(), [&](int a, int b) { return box.z[a] < box.z[b]; });
  return nearest_box_axis(axis, box) == k[0] && box.z[k[0]] <= ratio * box.z[k[1]] && hi - lo > 2.0 * box.z[k[0]];
}

SliderTurn slider_turn(const JointDecision& d, const Box& box, int symmetry_axis, const ResolveConfig& cfg) {
  if (d.type != MotionType::kTranslation || !(d.rotation->range.confidence > 0)) return SliderTurn::kNone;
  const TypeAnnotation& t = *d.translation;
  if (slides_off_face(t.axis, t.range.lo, t.range.hi, box, cfg.flat_slider_ratio)) return SliderTurn::kOffFace;
  if (cfg.symmetric_hinge_axis && cfg.symmetric_slider_turns && symmetry_axis >= 0 &&
      nearest_box_axis(t.axis, box) != symmetry_axis)
    return SliderTurn::kSideways;
  return SliderTurn::kNone;
}

Vec3f upright_box_axis(const Vec3f& axis, const Box& ybox, double max_degrees) {
  if (!(max_degrees > 0)) return axis;
  std::array<Vec3d, 3> axes;
  for (int k = 0; k < 3; ++k) axes[size_t(k)] = ybox.R.col(k).cast<double>().normalized();
  return nearest_axis_within(axis, axes, max_degrees);
}

Vec3f frame_axis(const Vec3f& axis, double up_rotation, double max_degrees) {
  if (!(max_degrees > 0)) return axis;
  const Mat3d R = rotation_about(Vec3d::UnitY(), up_rotation);
  const std::array<Vec3d, 3> frame = {Vec3d::UnitY(), R * Vec3d::UnitX(), R * Vec3d::UnitZ()};
  return nearest_axis_within(axis, frame, max_degrees);
}

std::vector<bool> supporting_roots(const std::vector<bool>& root, std::span<const double> footprint, double share) {
  if (root.size() != footprint.size())
    throw std::invalid_argument("[pipeline] supporting_roots: " + std::to_string(root.size()) + " labels, " +
                                std::to_string(footprint.size()) + " footprints");
  double widest = 0;
  for (size_t j = 0; j < root.size(); ++j)
    if (root[j]) widest = std::max(widest, footprint[j]);
  std::vector<bool> out(root.size());
  for (size_t j = 0; j < root.size(); ++j) out[j] = root[j] && footprint[j] >= share * widest;
  return out;
}

std::vector<PartStaticDecision> decide_static(std::span<const PartStaticInput> parts, const ResolveConfig& cfg) {
  const size_t n = parts.size();
  std::vector<PartStaticDecision> out(n);
  if (n == 0) return out;
  for (size_t j = 0; j < n; ++j) {
    double sum_mov = 0, sum_base = 0;
    int n_mov = 0, n_base = 0;
    for (const PartStaticInput& k : parts) {
      for (int32_t m : k.moving_group)
        if (m == int32_t(j)) {
          sum_mov += k.joint_confidence;
          ++n_mov;
          break;
        }
      if (k.base == int32_t(j)) sum_base += k.joint_confidence, ++n_base;
    }
    PartStaticDecision& d = out[j];
    d.c_mov = n_mov ? cfg.k3 * (sum_mov / n_mov) + cfg.k4_moving * n_mov : 1e-13;
    d.c_base = n_base ? cfg.k3 * (sum_base / n_base) + cfg.k5_base * n_base : 1e-13;
    const double w = cfg.root_static_weight;
    d.movable = (d.c_mov / d.c_base) / parts[j].sigma * (parts[j].root ? 1.0 : w);
    d.static_score = (d.c_base / d.c_mov) * parts[j].sigma * (parts[j].root ? w : 1.0);
    d.is_static = d.static_score > d.movable;
  }
  if (cfg.force_most_movable) {
    size_t best = 0;
    for (size_t j = 1; j < n; ++j)
      if (out[j].movable >= out[best].movable) best = j;  // last maximum [C]
    out[best].is_static = false;
  }
  const bool grounded = std::any_of(parts.begin(), parts.end(), [](const PartStaticInput& p) { return p.root; });
  if (cfg.force_most_static && (grounded || !cfg.force_static_needs_root)) {
    size_t best = 0;
    for (size_t j = 1; j < n; ++j)
      if (out[j].static_score >= out[best].static_score) best = j;
    out[best].is_static = true;
  }
  if (cfg.two_part_root_static && n == 2 && parts[0].root != parts[1].root) {
    const size_t r = parts[0].root ? 0 : 1;
    out[r].is_static = true, out[1 - r].is_static = false;
  }
  if (cfg.forced_static == ForcedStatic::kPartZero) {
    out[0].is_static = true;  // [C] largest_part_index never leaves 0 (G7)
  } else if (cfg.forced_static == ForcedStatic::kLargestArea) {
    size_t best = 0;
    for (size_t j = 1; j < n; ++j)
      if (parts[j].area > parts[best].area) best = j;
    out[best].is_static = true;
  }
  return out;
}

}  // namespace ukmd::pipeline
