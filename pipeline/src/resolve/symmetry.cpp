// Rotational symmetry about box axes (symmetry.h).
#include "ukmd/pipeline/resolve/symmetry.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <span>
#include <vector>

#include "ukmd/engine/kdtree.h"

namespace ukmd::pipeline {

namespace {
double spacing(const KdTree& tree, const Points& P) {
  double s = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const std::vector<Neighbor> nb = tree.knn(P.row(i).transpose(), 2);  // itself, then the nearest other
    if (nb.size() == 2) s += std::sqrt(double(nb[1].sq_dist));
  }
  return s / double(std::max<Eigen::Index>(P.rows(), 1));
}

// Turns of one cloud about its box axes, scored against the cloud itself: its KD-tree and its
// sampling spacing are built on the first score asked for and serve every axis and angle.
class TurnScorer {
 public:
  explicit TurnScorer(const Points& P) : P_(P) {}

  // Per angle: the mean distance from the cloud turned by it about box axis k (through box.c)
  // to the nearest original point, in units of the sampling spacing; empty for a degenerate
  // cloud.
  std::vector<double> scores(const Box& box, int k, std::span<const float> angles) {
    if (P_.rows() < 8) return {};
    if (!tree_) tree_.emplace(P_), h_ = spacing(*tree_, P_);
    if (!(h_ > 0)) return {};
    const Vec3f u = box.R.col(k).normalized();
    std::vector<double> out;
    for (const float angle : angles) {
      const Mat3f R = Eigen::AngleAxisf(angle, u).toRotationMatrix();
      Points Q = ((P_.rowwise() - box.c.transpose()) * R.transpose()).rowwise() + box.c.transpose();
      Eigen::VectorXi idx;
      Eigen::VectorXf d2;
      tree_->nearest(Q, idx, d2);
      out.push_back(double(d2.cwiseSqrt().mean()) / h_);
    }
    return out;
  }

 private:
  const Points& P_;
  std::optional<KdTree> tree_;
  double h_ = 0;
};

// The continuous test of symmetry_score: the worst of three turns (1e30 for a degenerate cloud).
double continuous_score(TurnScorer& t, const Box& box, int k) {
  const std::array<float, 3> angles = {0.7f, 1.6f, 2.5f};
  const std::vector<double> s = t.scores(box, k, angles);
  return s.empty() ? 1e30 : *std::max_element(s.begin(), s.end());
}

bool square_about(const Box& box, int k, double extent_ratio) {
  const float a = box.z[(k + 1) % 3], b = box.z[(k + 2) % 3];
  return std::abs(a - b) <= extent_ratio * std::max(a, b);
}
}  // namespace

double symmetry_score(const Points& P, const Box& box, int k) {
  TurnScorer t(P);
  return continuous_score(t, box, k);
}

int symmetry_axis(const Points& P, const Box& box, double tolerance, double extent_ratio) {
  TurnScorer t(P);
  int found = -1, count = 0;
  for (int k = 0; k < 3; ++k)
    if (square_about(box, k, extent_ratio) && continuous_score(t, box, k) < tolerance) found = k, ++count;
  return count == 1 ? found : -1;
}

int nfold_symmetry_axis(const Points& P, const Box& box, double tolerance, double contrast, double extent_ratio) {
  std::array<float, 6> angles;
  for (int n = 3; n <= 8; ++n) angles[size_t(n - 3)] = float(2 * std::numbers::pi / n);
  TurnScorer t(P);
  int found = -1, count = 0;
  for (int k = 0; k < 3; ++k) {
    if (!square_about(box, k, extent_ratio)) continue;
    const std::vector<double> s = t.scores(box, k, angles);
    if (s.empty()) continue;
    const auto [lo, hi] = std::minmax_element(s.begin(), s.end());
    if (*lo < tolerance && *hi >= contrast * *lo) found = k, ++count;
  }
  return count == 1 ? found : -1;
}

void turn_about_symmetry_axis(TypeAnnotation& hinge, const Box& box, int k, bool full_turn) {
  hinge.axis = box.R.col(k).normalized();
  hinge.pivot = box.c;
  if (full_turn) hinge.range.lo = -kFreeTurn, hinge.range.hi = kFreeTurn;
}

}  // namespace ukmd::pipeline
