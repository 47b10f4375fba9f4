// Rotational symmetry about box axes (symmetry.h).
#include "ukmd/pipeline/resolve/symmetry.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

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
}  // namespace

double symmetry_score(const Points& P, const Box& box, int k) {
  if (P.rows() < 8) return 1e30;
  const KdTree tree(P);
  const double h = spacing(tree, P);
  if (!(h > 0)) return 1e30;
  const Vec3f u = box.R.col(k).normalized();
  double worst = 0;
  for (const float angle : {0.7f, 1.6f, 2.5f}) {
    const Mat3f R = Eigen::AngleAxisf(angle, u).toRotationMatrix();
    Points Q = ((P.rowwise() - box.c.transpose()) * R.transpose()).rowwise() + box.c.transpose();
    Eigen::VectorXi idx;
    Eigen::VectorXf d2;
    tree.nearest(Q, idx, d2);
    worst = std::max(worst, double(d2.cwiseSqrt().mean()));
  }
  return worst / h;
}

int symmetry_axis(const Points& P, const Box& box, double tolerance, double extent_ratio) {
  int found = -1, count = 0;
  for (int k = 0; k < 3; ++k) {
    const float a = box.z[(k + 1) % 3], b = box.z[(k + 2) % 3];
    if (std::abs(a - b) > extent_ratio * std::max(a, b)) continue;
    if (symmetry_score(P, box, k) < tolerance) found = k, ++count;
  }
  return count == 1 ? found : -1;
}

void turn_about_symmetry_axis(TypeAnnotation& hinge, const Box& box, int k, bool full_turn) {
  hinge.axis = box.R.col(k).normalized();
  hinge.pivot = box.c;
  if (full_turn) hinge.range.lo = -kFreeTurn, hinge.range.hi = kFreeTurn;
}

}  // namespace ukmd::pipeline
