#include "ukmd/engine/mass.h"

#include <Eigen/Geometry>

#include "ukmd/engine/check.h"

namespace ukmd {
namespace {

// Eberly's per-axis subexpressions of the face integrals.
struct Sub {
  double f1, f2, f3, g0, g1, g2;
};
Sub sub(double w0, double w1, double w2) {
  const double t0 = w0 + w1, f1 = t0 + w2, t1 = w0 * w0, t2 = t1 + w1 * t0, f2 = t2 + w2 * f1;
  return {f1, f2, w0 * t1 + w1 * t2 + w2 * f2, f2 + w0 * (f1 + w0), f2 + w1 * (f1 + w1), f2 + w2 * (f1 + w2)};
}

}  // namespace

MassProperties solid_mass(const Mesh& solid, double density) {
  check_mesh(solid, "[solid_mass]");
  UKMD_CHECK(density > 0, "[solid_mass] density " << density << " must be positive");
  MassProperties out;
  if (solid.F.rows() == 0) return out;
  const Vec3d ref = solid.V.cast<double>().colwise().mean().transpose();
  // integrals of 1, x, y, z, x^2, y^2, z^2, xy, yz, zx over the solid (relative to ref)
  double in[10] = {};
  for (Eigen::Index f = 0; f < solid.F.rows(); ++f) {
    const Vec3d p0 = solid.V.row(solid.F(f, 0)).cast<double>().transpose() - ref;
    const Vec3d p1 = solid.V.row(solid.F(f, 1)).cast<double>().transpose() - ref;
    const Vec3d p2 = solid.V.row(solid.F(f, 2)).cast<double>().transpose() - ref;
    const Vec3d d = (p1 - p0).cross(p2 - p0);
    const Sub x = sub(p0.x(), p1.x(), p2.x()), y = sub(p0.y(), p1.y(), p2.y()), z = sub(p0.z(), p1.z(), p2.z());
    in[0] += d.x() * x.f1;
    in[1] += d.x() * x.f2;
    in[2] += d.y() * y.f2;
    in[3] += d.z() * z.f2;
    in[4] += d.x() * x.f3;
    in[5] += d.y() * y.f3;
    in[6] += d.z() * z.f3;
    in[7] += d.x() * (p0.y() * x.g0 + p1.y() * x.g1 + p2.y() * x.g2);
    in[8] += d.y() * (p0.z() * y.g0 + p1.z() * y.g1 + p2.z() * y.g2);
    in[9] += d.z() * (p0.x() * z.g0 + p1.x() * z.g1 + p2.x() * z.g2);
  }
  constexpr double kMult[10] = {1. / 6,  1. / 24, 1. / 24,  1. / 24,  1. / 60,
                                1. / 60, 1. / 60, 1. / 120, 1. / 120, 1. / 120};
  for (int i = 0; i < 10; ++i) in[i] *= kMult[i] * density;
  out.mass = in[0];
  if (out.mass == 0.0) return out;
  const Vec3d c(in[1] / in[0], in[2] / in[0], in[3] / in[0]);
  Eigen::Matrix3d& I = out.inertia;
  I(0, 0) = in[5] + in[6] - out.mass * (c.y() * c.y() + c.z() * c.z());
  I(1, 1) = in[4] + in[6] - out.mass * (c.z() * c.z() + c.x() * c.x());
  I(2, 2) = in[4] + in[5] - out.mass * (c.x() * c.x() + c.y() * c.y());
  I(0, 1) = I(1, 0) = -(in[7] - out.mass * c.x() * c.y());
  I(1, 2) = I(2, 1) = -(in[8] - out.mass * c.y() * c.z());
  I(0, 2) = I(2, 0) = -(in[9] - out.mass * c.z() * c.x());
  out.centre = c + ref;
  return out;
}

MassProperties box_mass(const Box& box, double density) {
  UKMD_CHECK(density > 0, "[box_mass] density " << density << " must be positive");
  const Vec3d e = 2.0 * box.z.cast<double>();  // full extents
  MassProperties out;
  out.mass = density * e.prod();
  out.centre = box.c.cast<double>();
  const Eigen::Vector3d d(e.y() * e.y() + e.z() * e.z(), e.z() * e.z() + e.x() * e.x(), e.x() * e.x() + e.y() * e.y());
  const Eigen::Matrix3d R = box.R.cast<double>();
  out.inertia = R * (out.mass / 12.0 * d).asDiagonal() * R.transpose();
  return out;
}

MassProperties combine(std::span<const MassProperties> parts) {
  MassProperties out;
  for (const MassProperties& p : parts) {
    out.mass += p.mass;
    out.centre += p.mass * p.centre;
  }
  if (!(out.mass != 0.0)) return {};
  out.centre /= out.mass;
  for (const MassProperties& p : parts) {
    const Vec3d r = p.centre - out.centre;
    out.inertia += p.inertia + p.mass * (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose());
  }
  return out;
}

}  // namespace ukmd
