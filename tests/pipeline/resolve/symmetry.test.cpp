// Rotational symmetry about box axes: found for a disc-like turntable and a knob, refused for
// flat plates (rectangular or square), a sphere and a bar with a pointer; n-fold symmetry
// found for spoked handwheels and refused for plates and round knobs.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <numbers>

#include "ukmd/engine/box.h"
#include "ukmd/engine/rng.h"
#include "ukmd/pipeline/resolve/symmetry.h"

using namespace ukmd;
using namespace ukmd::pipeline;

namespace {
constexpr double kPi = std::numbers::pi;

// Surface samples of a closed cylinder of radius r and height h about +Y, caps included by area.
Points cylinder(double r, double h, int n, Rng& rng) {
  Points P(n, 3);
  const double side = 2 * kPi * r * h, cap = kPi * r * r;
  for (int i = 0; i < n; ++i) {
    const double t = rng.uniform(0, 2 * kPi), pick = rng.uniform(0, side + 2 * cap);
    if (pick < side) {
      P.row(i) << float(r * std::cos(t)), float(rng.uniform(-h / 2, h / 2)), float(r * std::sin(t));
    } else {
      const double rr = r * std::sqrt(rng.uniform());
      P.row(i) << float(rr * std::cos(t)), float(pick < side + cap ? h / 2 : -h / 2), float(rr * std::sin(t));
    }
  }
  return P;
}

// Surface samples of an axis-aligned box with half-extents e (faces by area).
Points cuboid(const Vec3d& e, int n, Rng& rng) {
  Points P(n, 3);
  const double a[3] = {e.y() * e.z(), e.x() * e.z(), e.x() * e.y()};
  for (int i = 0; i < n; ++i) {
    double pick = rng.uniform(0, a[0] + a[1] + a[2]);
    const int f = pick < a[0] ? 0 : pick < a[0] + a[1] ? 1 : 2;
    Vec3d p(rng.uniform(-e.x(), e.x()), rng.uniform(-e.y(), e.y()), rng.uniform(-e.z(), e.z()));
    p[f] = rng.uniform() < 0.5 ? -e[f] : e[f];
    P.row(i) = p.cast<float>().transpose();
  }
  return P;
}

Points moved(const Points& P, const Mat3f& R, const Vec3f& t) { return (P * R.transpose()).rowwise() + t.transpose(); }
}  // namespace

TEST_CASE("symmetry_axis: a turntable and a knob, in any pose") {
  Rng rng(3);
  const Mat3f R = Eigen::AngleAxisf(0.6f, Vec3f(1, 2, 0.5f).normalized()).toRotationMatrix();
  const Vec3f t(0.3f, -0.2f, 1.0f);
  for (const auto& [r, h] : {std::pair{0.4, 0.02}, std::pair{0.08, 0.12}}) {
    const Points P = moved(cylinder(r, h, 512, rng), R, t);
    const Box b = min_volume_box(P);
    const int k = symmetry_axis(P, b);
    REQUIRE(k >= 0);
    CHECK(std::abs(b.R.col(k).normalized().dot(R.col(1))) > 0.995f);  // the cylinder's own axis
    CHECK(symmetry_score(P, b, k) < 1.2);
  }
}

TEST_CASE("symmetry_axis: plates, a sphere-like cube and a knob with a pointer are refused") {
  Rng rng(5);
  // A door-like plate and a square plate: turned in their plane they mostly land on
  // themselves, but the corners do not.
  for (const Vec3d& e : {Vec3d(0.3, 0.45, 0.015), Vec3d(0.4, 0.4, 0.015)}) {
    const Points P = cuboid(e, 512, rng);
    CHECK(symmetry_axis(P, min_volume_box(P)) == -1);
  }
  // A cube: equal extents everywhere, symmetric under none of the test angles.
  const Points C = cuboid(Vec3d(0.2, 0.2, 0.2), 512, rng);
  CHECK(symmetry_axis(C, min_volume_box(C)) == -1);
  // A knob with a bar across its face: no longer symmetric.
  Points K = cylinder(0.08, 0.05, 400, rng);
  Points bar = cuboid(Vec3d(0.075, 0.02, 0.012), 112, rng);
  bar.col(1).array() += 0.045f;
  Points KB(K.rows() + bar.rows(), 3);
  KB << K, bar;
  CHECK(symmetry_axis(KB, min_volume_box(KB)) == -1);
}

namespace {
// A handwheel about +Y: a hub and `spokes` bars in the x-z plane, 1024 samples.
Points handwheel(int spokes, Rng& rng) {
  Points W(1024, 3);
  const int each = 768 / spokes, hub = 1024 - each * spokes;
  W.topRows(hub) = cylinder(0.03, 0.04, hub, rng);
  for (int s = 0; s < spokes; ++s) {
    Points bar = cuboid(Vec3d(0.1, 0.012, 0.012), each, rng);
    bar.col(0).array() += 0.1f;
    const Mat3f R = Eigen::AngleAxisf(float(2 * kPi * s / spokes), Vec3f::UnitY()).toRotationMatrix();
    W.middleRows(hub + s * each, each) = moved(bar, R, Vec3f::Zero());
  }
  return W;
}
}  // namespace

TEST_CASE("nfold_symmetry_axis: spoked handwheels in any pose, not plates or round knobs") {
  Rng rng(11);
  const Mat3f R = Eigen::AngleAxisf(0.9f, Vec3f(0.3f, 1, -0.6f).normalized()).toRotationMatrix();
  const Vec3f t(-0.4f, 0.25f, 0.7f);
  for (const int spokes : {4, 8}) {
    const Points P = moved(handwheel(spokes, rng), R, t);
    const Box b = min_volume_box(P);
    CHECK(symmetry_axis(P, b) == -1);  // not under every turn
    const int k = nfold_symmetry_axis(P, b);
    REQUIRE(k >= 0);
    CHECK(std::abs(b.R.col(k).normalized().dot(R.col(1))) > 0.995f);
  }
  // Plates turned in their plane score alike at every n; a round knob at every n (the
  // continuous rule's case, not this one's).
  for (const Vec3d& e : {Vec3d(0.3, 0.45, 0.015), Vec3d(0.4, 0.4, 0.015)}) {
    const Points P = cuboid(e, 1024, rng);
    CHECK(nfold_symmetry_axis(P, min_volume_box(P)) == -1);
  }
  const Points K = cylinder(0.08, 0.05, 1024, rng);
  CHECK(nfold_symmetry_axis(K, min_volume_box(K)) == -1);
}

TEST_CASE("turn_about_symmetry_axis: the box axis through its centre, and a free turn when asked") {
  Box b;
  b.c = Vec3f(0.1f, 0.2f, -0.3f);
  b.R = Eigen::AngleAxisf(0.4f, Vec3f::UnitZ()).toRotationMatrix();
  TypeAnnotation fitted;
  fitted.axis = Vec3f(0, 0, 1);
  fitted.pivot = Vec3f(1, 1, 1);
  fitted.range.lo = -0.2, fitted.range.hi = 1.57;  // a quarter turn of the box, as fits find
  for (const bool full : {false, true}) {
    TypeAnnotation h = fitted;
    turn_about_symmetry_axis(h, b, 1, full);
    CHECK((h.axis - b.R.col(1)).norm() < 1e-6f);
    CHECK((h.pivot - b.c).norm() == 0);
    CHECK(h.range.lo == doctest::Approx(full ? -2 * kPi : -0.2));
    CHECK(h.range.hi == doctest::Approx(full ? 2 * kPi : 1.57));
  }
}
