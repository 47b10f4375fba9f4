// Hinge pivots from contact points (contact_pivot.h).
#include "ukmd/pipeline/resolve/contact_pivot.h"

#include <cmath>
#include <limits>
#include <numbers>

#include "ukmd/engine/box.h"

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

ContactLine contact_line(const Points& P) {
  ContactLine line;
  if (P.rows() < 3) return line;
  const PrincipalAxes pa = principal_axes(P);
  const Vec3d& l = pa.values;  // ascending
  if (!(l(2) > 0)) return line;
  line.elongation = l(1) > 0 ? std::sqrt(l(2) / l(1)) : std::numeric_limits<double>::infinity();
  line.direction = pa.vectors.col(2).cast<float>().normalized();
  return line;
}

std::optional<Vec3f> contact_axis(const Joint& joint, const Vec3f& axis, double min_elongation) {
  if (!(min_elongation > 0) || joint.contact_mov.empty() || !(axis.norm() > 0)) return std::nullopt;
  const ContactLine line = contact_line(joint.mov_pc(joint.contact_mov, Eigen::all));
  const double cross = std::cos(kContactAxisAngle * std::numbers::pi / 180.0);
  if (line.elongation < min_elongation || std::abs(line.direction.dot(axis.normalized())) >= cross) return std::nullopt;
  return Vec3f(joint.mov_box.R.col(nearest_box_axis(line.direction, joint.mov_box)).normalized());
}

}  // namespace ukmd::pipeline
