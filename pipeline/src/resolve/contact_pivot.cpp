// Hinge pivots from contact points (contact_pivot.h).
#include "ukmd/pipeline/resolve/contact_pivot.h"

#include <cmath>

namespace ukmd::pipeline {

double spread_across_axis(const Points& P, const Vec3f& axis) {
  if (P.rows() < 2 || !(axis.norm() > 0)) return 0.0;
  const Eigen::Vector3d a = axis.cast<double>().normalized();
  const Eigen::RowVector3d m = P.cast<double>().colwise().mean();
  double sum = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Eigen::Vector3d r = (P.row(i).cast<double>() - m).transpose();
    sum += (r - r.dot(a) * a).squaredNorm();
  }
  return std::sqrt(sum / double(P.rows()));
}

std::optional<Vec3f> contact_pivot(const Joint& joint, const Vec3f& axis, double max_spread) {
  if (joint.contact_mov.empty()) return std::nullopt;
  const Points C = joint.mov_pc(joint.contact_mov, Eigen::all);
  const double diag = 2.0 * double(joint.mov_box.z.norm());
  if (spread_across_axis(C, axis) > max_spread * diag) return std::nullopt;
  return Vec3f(C.colwise().mean().transpose());
}

}  // namespace ukmd::pipeline
