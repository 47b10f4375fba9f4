#include "ukmd/pipeline/motion_joint.h"

#include <algorithm>
#include <cmath>

#include "ukmd/engine/box.h"
#include "ukmd/engine/check.h"

namespace ukmd::pipeline {

void contact_indices(const Points& M, const Points& B, int contact_count, double contact_step,
                     std::vector<int32_t>& moving_idx, std::vector<int32_t>& base_idx) {
  UKMD_CHECK(M.rows() > 0 && B.rows() > 0, "[pipeline] contact_indices: empty cloud");
  UKMD_CHECK(contact_step > 0, "[pipeline] contact_indices: step must be positive");
  const int64_t nm = M.rows(), nb = B.rows();
  const int64_t want = std::min<int64_t>(contact_count, nm * nb);
  std::vector<float> dist(static_cast<size_t>(nm * nb));
  for (int64_t i = 0; i < nm; ++i)
    for (int64_t j = 0; j < nb; ++j) dist[i * nb + j] = (M.row(i) - B.row(j)).norm();
  moving_idx.clear(), base_idx.clear();
  if (want <= 0) return;
  // The reference grows tau by `step` until >= want entries satisfy d < tau; the want-th
  // smallest distance tells where that happens without rescanning the matrix every step.
  std::vector<float> sorted = dist;
  std::nth_element(sorted.begin(), sorted.begin() + (want - 1), sorted.end());
  const double kth = sorted[want - 1];
  double tau = 0;
  while (!(kth < tau)) tau += contact_step;  // accumulated like the reference's float loop
  for (int64_t e = 0; e < nm * nb && static_cast<int64_t>(moving_idx.size()) < want; ++e)
    if (dist[e] < tau) {
      moving_idx.push_back(static_cast<int32_t>(e / nb));
      base_idx.push_back(static_cast<int32_t>(e % nb));
    }
}

MotionJoint make_motion_joint(Points moving, Points base, int contact_count, double contact_step) {
  UKMD_CHECK(moving.rows() > 0, "[pipeline] make_motion_joint: empty moving cloud");
  MotionJoint j;
  j.moving = std::move(moving);
  j.base = std::move(base);
  j.moving_box = min_volume_box(j.moving);
  j.moving_ybox = y_aligned_box(j.moving);
  if (j.base.rows() > 0) {
    j.base_box = y_aligned_box(j.base);
    contact_indices(j.moving, j.base, contact_count, contact_step, j.contact_moving, j.contact_base);
  }
  return j;
}

}  // namespace ukmd::pipeline
