#include "ukmd/pipeline/motion/motion_init.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include "ukmd/engine/box.h"

namespace ukmd::pipeline {

std::vector<Vec3f> axes_by_extent(const Box& box) {
  std::array<int, 3> order{0, 1, 2};
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return box.z[a] > box.z[b]; });
  std::vector<Vec3f> out;
  for (int a : order) out.push_back(box.R.col(a).normalized());
  return out;
}

std::vector<Vec3f> key_points(const Box& box) {
  const auto faces = box_face_centers(box);
  std::array<int, 6> order{0, 1, 2, 3, 4, 5};
  std::array<float, 6> d{};
  for (int f = 0; f < 6; ++f) d[f] = (faces.row(f).transpose() - box.c).norm();
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return d[a] > d[b]; });
  std::vector<Vec3f> out{box.c};
  for (int f : order) out.push_back(faces.row(f).transpose());
  return out;
}

std::vector<Vec3f> slider_held_axes(const MotionJoint& joint, bool with_ybox, double distinct_degrees) {
  if (!with_ybox) return axes_by_extent(joint.moving_box);
  std::vector<Vec3f> out = axes_by_extent(joint.moving_ybox);
  const float same = float(std::cos(distinct_degrees * M_PI / 180.0));
  for (const Vec3f& a : axes_by_extent(joint.moving_box))
    if (std::none_of(out.begin(), out.end(), [&](const Vec3f& b) { return std::abs(a.dot(b)) > same; }))
      out.push_back(a);
  return out;
}

int motion_init_count(const MotionConfig& cfg) {
  if (cfg.type == MotionType::kRotation) return std::clamp(cfg.hinge_axes, 0, 3) * std::clamp(cfg.hinge_pivots, 0, 7);
  if (cfg.slider_box_axes) return cfg.slider_ybox_axes ? 6 : 3;
  return std::clamp(cfg.slider_axes, 0, 3);
}

std::vector<MotionInit> motion_inits(const MotionJoint& joint, const MotionConfig& cfg) {
  const auto axes = axes_by_extent(joint.moving_ybox);
  std::vector<MotionInit> out;
  if (cfg.type == MotionType::kRotation) {
    const auto keys = key_points(joint.moving_box);
    for (int i = 0; i < std::min<int>(cfg.hinge_axes, 3); ++i)
      for (int j = 0; j < std::min<int>(cfg.hinge_pivots, 7); ++j) out.push_back({axes[i], keys[j]});
  } else if (cfg.slider_box_axes) {
    const auto box_axes = slider_held_axes(joint, cfg.slider_ybox_axes, cfg.slider_distinct_degrees);
    const auto& b = joint.axis_blocked;
    const bool gate = cfg.slider_clearance && b.size() == box_axes.size();
    const float bound =
        gate ? float(cfg.clearance_ratio * (*std::min_element(b.begin(), b.end()) + cfg.clearance_floor)) : 0;
    for (size_t i = 0; i < box_axes.size(); ++i)
      if (!gate || b[i] <= bound) out.push_back({box_axes[i], joint.moving_box.c});
  } else {
    for (int i = 0; i < std::min<int>(cfg.slider_axes, 3); ++i) out.push_back({axes[i], joint.moving_box.c});
  }
  return out;
}

Vec3f snap_axis(const Vec3f& axis, const MotionJoint& joint, float threshold) {
  const Vec3f a = axis.normalized();
  std::array<Vec3f, 9> cand{Vec3f::UnitY(), Vec3f::UnitX(), Vec3f::UnitZ()};
  for (int k = 0; k < 3; ++k) cand[3 + k] = joint.moving_box.R.col(k);
  for (int k = 0; k < 3; ++k) cand[6 + k] = joint.base_box.R.col(k);
  int best = -1;
  float best_dot = -1;
  for (int k = 0; k < 9; ++k) {
    const float d = std::abs(a.dot(cand[k]));
    if (d > best_dot) best_dot = d, best = k;  // strict: the first candidate wins ties
  }
  if (best >= 0 && best_dot > threshold) return cand[best];
  return a;
}

}  // namespace ukmd::pipeline
