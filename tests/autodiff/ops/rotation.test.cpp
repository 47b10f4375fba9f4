#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "grad_registry.h"
#include "ukmd/autodiff/ops.h"
#include "ukmd/engine/rng.h"

using namespace ukmd;
using ad::Shape;
using ad::Tape;
using ad::Var;
using Args = std::span<const Var<double>>;

namespace {
using test::rand_input;

// Row-major rotations by `angle` about each axis given, one after the other: a [n,3,3] input.
ad::GradInput rotations(std::initializer_list<std::pair<Eigen::Vector3d, double>> rs) {
  ad::GradInput in{Shape{static_cast<int64_t>(rs.size()), 3, 3}, {}, true};
  for (const auto& [axis, angle] : rs) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) in.value.push_back(R(i, j));
  }
  return in;
}

UKMD_GRAD_CASE("matrix_to_axis_angle (composed)", [](Tape<double>&, Args x) { return ad::matrix_to_axis_angle(x[0]); },
               {rotations({{{0.3, 1.0, 0.2}, 0.4}, {{1.0, 0.2, 0.1}, 2.8}, {{0.2, 0.1, 1.0}, -1.3}})});
UKMD_GRAD_CASE("rot6d_to_matrix (composed)", [](Tape<double>&, Args x) { return ad::rot6d_to_matrix(x[0]); },
               {rand_input({3, 6}, 430)});

// Every branch of matrix_to_quat: near the identity (w largest), then half turns and more
// about axes near x, y and z (that diagonal entry largest).
UKMD_GRAD_CASE(
    "matrix_to_quat, each branch", [](Tape<double>&, Args x) { return ad::matrix_to_quat(x[0]); },
    {rotations({{{0.3, 1.0, 0.2}, 0.4}, {{1.0, 0.2, 0.1}, 2.8}, {{0.1, 1.0, 0.3}, -2.9}, {{0.2, 0.1, 1.0}, 3.0}})});

UKMD_GRAD_CASE("axis_angle_to_matrix", [](Tape<double>&, Args x) { return ad::axis_angle_to_matrix(x[0], x[1]); },
               {rand_input({4, 3}, 401, 0.2, 1.5), rand_input({4}, 402, -3, 3)});
UKMD_GRAD_CASE("axis_angle_to_matrix broadcast axis [3], angles [2,3]",
               [](Tape<double>&, Args x) { return ad::axis_angle_to_matrix(x[0], x[1]); },
               {rand_input({3}, 403, 0.2, 1.5), rand_input({2, 3}, 404, -3, 3)});
UKMD_GRAD_CASE("axis_angle_to_matrix angle from the axis (input used twice)",
               [](Tape<double>&, Args x) { return ad::axis_angle_to_matrix(x[0], ad::sum(x[0], -1)); },
               {rand_input({3, 3}, 405, 0.2, 1.5)});
UKMD_GRAD_CASE("rot_y", [](Tape<double>&, Args x) { return ad::rot_y(x[0]); }, {rand_input({2, 3}, 406, -3, 3)});
UKMD_GRAD_CASE("quat_to_matrix", [](Tape<double>&, Args x) { return ad::quat_to_matrix(x[0]); },
               {rand_input({5, 4}, 407)});
UKMD_GRAD_CASE("rotate_points [3,3] x [n,3]", [](Tape<double>&, Args x) { return ad::rotate_points(x[1], x[0]); },
               {rand_input({3, 3}, 408), rand_input({6, 3}, 409)});
UKMD_GRAD_CASE("rotate_points broadcast [b,3,3] x [n,3]",
               [](Tape<double>&, Args x) { return ad::rotate_points(x[1], x[0]); },
               {rand_input({2, 3, 3}, 410), rand_input({5, 3}, 411)});
UKMD_GRAD_CASE("rotate_points rotating the matrix itself (input used twice)",
               [](Tape<double>&, Args x) { return ad::rotate_points(x[0], x[0]); }, {rand_input({3, 3}, 412)});
UKMD_GRAD_CASE("transform_points", [](Tape<double>&, Args x) { return ad::transform_points(x[0], x[1], x[2], x[3]); },
               {rand_input({7, 3}, 413), rand_input({3, 3}, 414), rand_input({3}, 415), rand_input({3}, 416)});
UKMD_GRAD_CASE("transform_points batched, shared rotation and points, pivot = translation",
               [](Tape<double>&, Args x) { return ad::transform_points(x[0], x[1], x[2], x[2]); },
               {rand_input({4, 3}, 417), rand_input({3, 3}, 418), rand_input({2, 3}, 419)});
UKMD_GRAD_CASE("hinge: transform_points(P, axis_angle_to_matrix(a, t), 0, pivot)",
               [](Tape<double>& t, Args x) {
                 return ad::transform_points(x[0], ad::axis_angle_to_matrix(x[1], x[2]), t.constant({3}, 0.0), x[3]);
               },
               {rand_input({2, 5, 3}, 420), rand_input({2, 3}, 421, 0.2, 1), rand_input({2}, 422),
                rand_input({2, 3}, 423)});

std::vector<double> rand_vec(int64_t n, uint64_t seed, double lo = -1, double hi = 1) {
  Rng rng(seed);
  std::vector<double> v(n);
  for (double& e : v) e = rng.uniform(lo, hi);
  return v;
}

void check_rotation(const double* R) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += R[i * 3 + k] * R[j * 3 + k];
      CHECK(s == doctest::Approx(i == j ? 1.0 : 0.0).epsilon(1e-12));
    }
  const double det =
      R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) + R[2] * (R[3] * R[7] - R[4] * R[6]);
  CHECK(det == doctest::Approx(1.0).epsilon(1e-12));
}
}  // namespace

TEST_CASE("Rodrigues, quaternion and rot_y agree and give proper rotations") {
  Tape<double> t;
  const int n = 6;
  const auto axes = rand_vec(n * 3, 1, -2, 2), angles = rand_vec(n, 2, -3, 3);
  std::vector<double> quats(n * 4);
  for (int r = 0; r < n; ++r) {
    const double* a = &axes[r * 3];
    const double len = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    const double h = angles[r] / 2, scale = 3.7;  // a non-unit quaternion: normalised inside
    quats[r * 4] = scale * std::cos(h);
    for (int j = 0; j < 3; ++j) quats[r * 4 + 1 + j] = scale * std::sin(h) * a[j] / len;
  }
  Var<double> Ra = ad::axis_angle_to_matrix(t.constant({n, 3}, axes.data()), t.constant({n}, angles.data()));
  Var<double> Rq = ad::quat_to_matrix(t.constant({n, 4}, quats.data()));
  REQUIRE(Ra.shape() == Shape{n, 3, 3});
  REQUIRE(Rq.shape() == Shape{n, 3, 3});
  for (int i = 0; i < n * 9; ++i) CHECK(Ra.data()[i] == doctest::Approx(Rq.data()[i]).epsilon(1e-12));
  for (int r = 0; r < n; ++r) check_rotation(Ra.data() + r * 9);

  const double up[3] = {0, 2, 0};
  Var<double> ang = t.constant({n}, angles.data());
  Var<double> Ry = ad::rot_y(ang), Ru = ad::axis_angle_to_matrix(t.constant({3}, up), ang);
  for (int i = 0; i < n * 9; ++i) CHECK(Ry.data()[i] == doctest::Approx(Ru.data()[i]).epsilon(1e-12));
  // Right-handed about +Y: a quarter turn takes +Z to +X.
  const double quarter = M_PI / 2, ez[3] = {0, 0, 1};
  Var<double> p = ad::rotate_points(t.constant({1, 3}, ez), ad::rot_y(t.scalar(quarter)));
  CHECK(p.data()[0] == doctest::Approx(1.0));
  CHECK(std::abs(p.data()[2]) < 1e-12);
}

TEST_CASE("rotate_points is P R^T and transform_points is the hinge motion") {
  Tape<double> t;
  const int b = 2, n = 5;
  const auto pv = rand_vec(n * 3, 3), av = rand_vec(b * 3, 4, 0.3, 1), tv = rand_vec(b, 5, -3, 3);
  const auto cv = rand_vec(3, 6), sv = rand_vec(3, 7);
  Var<double> P = t.constant({n, 3}, pv.data());
  Var<double> R = ad::axis_angle_to_matrix(t.constant({b, 3}, av.data()), t.constant({b}, tv.data()));
  Var<double> c = t.constant({3}, cv.data()), s = t.constant({3}, sv.data());
  Var<double> Y = ad::rotate_points(P, R);
  Var<double> Y2 = ad::matmul(ad::expand(P, {b, n, 3}), ad::transpose(R, 1, 2));
  REQUIRE(Y.shape() == Shape{b, n, 3});
  for (int i = 0; i < b * n * 3; ++i) CHECK(Y.data()[i] == doctest::Approx(Y2.data()[i]).epsilon(1e-12));

  Var<double> Z = ad::transform_points(P, R, s, c);
  Var<double> Z2 = ad::rotate_points(P - c, R) + c + s;
  for (int i = 0; i < b * n * 3; ++i) CHECK(Z.data()[i] == doctest::Approx(Z2.data()[i]).epsilon(1e-12));

  // The hinge keeps every point's distance to the axis line through the pivot, and points on
  // the axis stay put.
  Var<double> H = ad::transform_points(P, R, t.constant({3}, 0.0), c);
  for (int bi = 0; bi < b; ++bi) {
    const double* a = &av[bi * 3];
    const double len = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
    auto dist_to_axis = [&](const double* x) {
      double d[3], proj = 0, sq = 0;
      for (int j = 0; j < 3; ++j) d[j] = x[j] - cv[j], proj += d[j] * a[j] / len;
      for (int j = 0; j < 3; ++j) sq += std::pow(d[j] - proj * a[j] / len, 2);
      return std::sqrt(sq);
    };
    for (int i = 0; i < n; ++i)
      CHECK(dist_to_axis(H.data() + (bi * n + i) * 3) == doctest::Approx(dist_to_axis(&pv[i * 3])).epsilon(1e-12));
    double on_axis[3];
    for (int j = 0; j < 3; ++j) on_axis[j] = cv[j] + 0.7 * a[j];
    Var<double> q =
        ad::transform_points(t.constant({1, 3}, on_axis), ad::slice(R, 0, bi, bi + 1), t.constant({3}, 0.0), c);
    for (int j = 0; j < 3; ++j) CHECK(q.data()[j] == doctest::Approx(on_axis[j]).epsilon(1e-12));
  }
}

TEST_CASE("rotations work in float over a 1024-point cloud") {
  Tape<float> t;
  std::vector<float> pv(1024 * 3);
  for (size_t i = 0; i < pv.size(); ++i) pv[i] = std::sin(0.37f * float(i));
  const float axis[3] = {0.f, 1.f, 0.f};
  Var<float> P = t.leaf({1024, 3}, pv.data());
  Var<float> ang = t.leaf({}, std::vector<float>{0.5f}.data());
  Var<float> Y = ad::transform_points(P, ad::axis_angle_to_matrix(t.constant({3}, axis), ang), t.constant({3}, 0.f),
                                      t.constant({3}, 0.f));
  Var<float> Y2 = ad::rotate_points(P, ad::rot_y(ang));
  for (int i = 0; i < 1024 * 3; ++i) CHECK(Y.data()[i] == doctest::Approx(Y2.data()[i]).epsilon(1e-5));
  t.backward(ad::sum(ad::square(Y - P)));
  CHECK(std::isfinite(ang.grad()[0]));
  CHECK(ang.grad()[0] > 0);  // turning further from the start increases the displacement
}

TEST_CASE("rotation shape errors name the op and the shapes") {
  Tape<float> t;
  auto expect_error = [](auto&& f, const char* op, const char* s1, const char* s2) {
    try {
      f();
      FAIL("expected an error");
    } catch (const std::invalid_argument& e) {
      const std::string msg = e.what();
      CHECK_MESSAGE(msg.find(op) != std::string::npos, msg);
      CHECK_MESSAGE(msg.find(s1) != std::string::npos, msg);
      CHECK_MESSAGE(msg.find(s2) != std::string::npos, msg);
    }
  };
  Var<float> ax = t.constant({2, 3}, 1.f), an = t.constant({3}, 1.f), P = t.constant({4, 3}, 1.f);
  Var<float> R2 = t.constant({2, 3, 3}, 1.f), P3 = t.constant({3, 4, 3}, 1.f), v3 = t.constant({3}, 0.f);
  expect_error([&] { (void)ad::axis_angle_to_matrix(ax, an); }, "axis_angle_to_matrix", "[2,3]", "[3]");
  expect_error([&] { (void)ad::rotate_points(P3, R2); }, "rotate_points", "[2,3,3]", "[3,4,3]");
  expect_error([&] { (void)ad::transform_points(P, R2, v3, t.constant({4}, 0.f)); }, "transform_points", "[4,3]",
               "[4]");
  expect_error([&] { (void)ad::quat_to_matrix(P); }, "quat_to_matrix", "[4,3]", "[..,4]");
}

TEST_CASE("rot6d_to_matrix: a rotation whose first two columns are the inputs' Gram-Schmidt") {
  Tape<double> t;
  const double x[] = {2, 0, 0, 1, 3, 0, 0.3, -1.2, 0.5, 0.9, 0.1, -0.4};
  Var<double> R = ad::rot6d_to_matrix(t.constant({2, 6}, x));
  REQUIRE(R.shape() == Shape({2, 3, 3}));
  // first: a1 along x, a2 in the xy plane -> the identity
  for (int i = 0; i < 9; ++i) CHECK(R.data()[i] == doctest::Approx(i % 4 == 0 ? 1.0 : 0.0));
  Eigen::Matrix3d M;
  for (int i = 0; i < 9; ++i) M(i / 3, i % 3) = R.data()[9 + i];
  CHECK((M.transpose() * M - Eigen::Matrix3d::Identity()).norm() < 1e-12);
  CHECK(M.determinant() == doctest::Approx(1.0));
  CHECK((M.col(0) - Eigen::Vector3d(0.3, -1.2, 0.5).normalized()).norm() < 1e-12);
  CHECK_THROWS_AS((void)ad::rot6d_to_matrix(t.constant({2, 3}, x)), std::invalid_argument);
  const std::vector<double> big(2 * 2 * 2 * 6, 0.5);
  CHECK_THROWS_AS((void)ad::rot6d_to_matrix(t.constant({2, 2, 2, 6}, big.data())), std::invalid_argument);
}

TEST_CASE("matrix_to_axis_angle inverts axis_angle_to_matrix for angles in (0, pi)") {
  Tape<double> t;
  const double axes[] = {0.3, 1.0, 0.2, 1.0, -0.2, 0.1, 0.0, 0.0, 1.0};
  const double angles[] = {0.4, 2.8, -1.3};  // the last comes back as 1.3 about -z
  Var<double> R = ad::axis_angle_to_matrix(t.constant({3, 3}, axes), t.constant({3}, angles));
  Var<double> v = ad::matrix_to_axis_angle(R);
  REQUIRE(v.shape() == Shape({3, 3}));
  for (int r = 0; r < 3; ++r) {
    const Eigen::Vector3d u = Eigen::Vector3d(axes[3 * r], axes[3 * r + 1], axes[3 * r + 2]).normalized() * angles[r];
    CHECK((Eigen::Vector3d(v.data()[3 * r], v.data()[3 * r + 1], v.data()[3 * r + 2]) - u).norm() < 1e-12);
  }
}

TEST_CASE("matrix_to_quat inverts quat_to_matrix on every branch, w >= 0, batched") {
  Tape<double> t;
  Rng rng(31);
  std::vector<double> q(6 * 4);
  for (double& v : q) v = rng.uniform(-1, 1);
  q[4 * 1 + 0] = 0.01;  // small w: one of the diagonal branches
  q[4 * 2 + 0] = -0.9;  // a negative w comes back as the same rotation with w > 0
  Var<double> R = ad::quat_to_matrix(t.constant({2, 3, 4}, q.data()));
  Var<double> back = ad::matrix_to_quat(R);
  REQUIRE(back.shape() == Shape({2, 3, 4}));
  for (int r = 0; r < 6; ++r) {
    const Eigen::Vector4d a(q[4 * r], q[4 * r + 1], q[4 * r + 2], q[4 * r + 3]);
    const Eigen::Vector4d u = a.normalized() * (a[0] < 0 ? -1.0 : 1.0);
    const Eigen::Vector4d b(back.data()[4 * r], back.data()[4 * r + 1], back.data()[4 * r + 2], back.data()[4 * r + 3]);
    CAPTURE(r);
    CHECK((u - b).norm() < 1e-12);
    CHECK(b[0] >= 0);
  }
  Var<double> bad = t.constant({4, 3}, q.data());
  CHECK_THROWS_AS((void)ad::matrix_to_quat(bad), std::invalid_argument);
}

TEST_CASE("rotation: a single angle is shape [], and [1] a batch of one, as rotation.h documents") {
  Tape<double> t;
  const double axis[3] = {0, 1, 0};
  Var<double> a = t.constant({3}, axis);
  const Var<double> single = ad::axis_angle_to_matrix(a, t.scalar(0.5));
  const Var<double> batch = ad::axis_angle_to_matrix(a, t.constant({1}, 0.5));
  CHECK(single.shape() == ad::Shape{3, 3});
  CHECK(batch.shape() == ad::Shape{1, 3, 3});
  CHECK(ad::rot_y(t.scalar(0.5)).shape() == ad::Shape{3, 3});
  for (int i = 0; i < 9; ++i) CHECK(single.data()[i] == batch.data()[i]);
  // a batched matrix rotates an unbatched cloud into a batch of one
  const double p[3] = {1, 0, 0};
  CHECK(ad::rotate_points(t.constant({1, 3}, p), batch).shape() == ad::Shape{1, 1, 3});
  CHECK(ad::rotate_points(t.constant({1, 3}, p), single).shape() == ad::Shape{1, 3});
}
