#include <doctest/doctest.h>

#include <cmath>
#include <set>
#include <utility>

#include <Eigen/Geometry>

#include "ukmd/engine/box.h"
#include "ukmd/engine/convex_hull.h"
#include "ukmd/engine/mesh.h"
#include "ukmd/engine/rng.h"
#include "ukmd/engine/sampling.h"

using ukmd::Box;
using ukmd::Points;
using ukmd::Vec3f;

namespace {

ukmd::Mat3f random_rotation(ukmd::Rng& rng) {
  Eigen::Quaterniond q{rng.normal(), rng.normal(), rng.normal(), rng.normal()};
  return q.normalized().toRotationMatrix().cast<float>();
}

// The 12-triangle surface of `box` (outward winding not needed for sampling). Its own
// triangulation, not ukmd::box_mesh's: the hull figures below were measured on its samples.
ukmd::Mesh sampling_mesh(const Box& box) {
  ukmd::Mesh m;
  m.V = ukmd::box_corners(box);
  m.F.resize(12, 3);
  // Corner k has bit a set when it is on the + side of axis a.
  m.F << 0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4, 2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2, 1, 3, 7, 1, 7, 5;
  return m;
}

// A box at the origin, randomly turned, half extents in [0.01, 1).
Box random_box(ukmd::Rng& rng) {
  Box b;
  b.R = random_rotation(rng);
  b.z = Vec3f{float(rng.uniform(0.01, 1)), float(rng.uniform(0.01, 1)), float(rng.uniform(0.01, 1))};
  return b;
}

// How far the farthest point of X lies outside the planes of h's faces (0 when all inside).
double farthest_outside(const ukmd::PointsD& X, const ukmd::Hull3& h) {
  double worst = 0;
  for (const auto& f : h.faces) {
    const ukmd::Vec3d p = X.row(f[0]), q = X.row(f[1]), r = X.row(f[2]);
    const ukmd::Vec3d n = (q - p).cross(r - p).normalized();
    worst = std::max(worst, ((X.rowwise() - p.transpose()) * n).maxCoeff());
  }
  return worst;
}

void check_frame(const Box& b) {
  CHECK((b.R.transpose() * b.R - ukmd::Mat3f::Identity()).cwiseAbs().maxCoeff() < 1e-5f);
  CHECK(b.R.determinant() == doctest::Approx(1.0).epsilon(1e-5));
  CHECK(b.z.minCoeff() >= ukmd::kMinHalfExtent);
  CHECK(b.c.allFinite());
}

bool all_inside(const Box& b, const Points& X, float tol) {
  return ukmd::points_in_box(b, X, tol).size() == size_t(X.rows());
}

}  // namespace

TEST_CASE("convex_hull_3d: closed, outward, and only extreme points as vertices") {
  ukmd::Rng rng(1);
  // Lattice 5x5x5 (massively coplanar and collinear) plus random interior points.
  ukmd::PointsD X(125 + 200, 3);
  int r = 0;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k) X.row(r++) << i, j, k;
  for (; r < X.rows(); ++r) X.row(r) << rng.uniform(0, 4), rng.uniform(0, 4), rng.uniform(0, 4);
  const ukmd::Hull3 h = ukmd::convex_hull_3d(X);
  REQUIRE(!h.empty());
  CHECK(h.vertices.size() == 8);
  // Every directed edge once, with its reverse: a closed oriented 2-manifold.
  std::set<std::pair<int, int>> edges;
  for (const auto& f : h.faces)
    for (int e = 0; e < 3; ++e) CHECK(edges.insert({f[e], f[(e + 1) % 3]}).second);
  for (const auto& [a, b] : edges) CHECK(edges.count({b, a}) == 1);
  CHECK(h.vertices.size() + h.faces.size() - edges.size() / 2 == 2);  // Euler
  // All points on the inner side of every face.
  for (const auto& f : h.faces) {
    const ukmd::Vec3d a = X.row(f[0]), b = X.row(f[1]), c = X.row(f[2]);
    const ukmd::Vec3d n = (b - a).cross(c - a).normalized();
    CHECK(((X.rowwise() - a.transpose()) * n).maxCoeff() < 1e-9);
  }
}

TEST_CASE("convex_hull_3d on sphere points keeps them all, degenerate sets give empty") {
  ukmd::Rng rng(2);
  ukmd::PointsD S(300, 3);
  for (int i = 0; i < S.rows(); ++i) {
    ukmd::Vec3d v{rng.normal(), rng.normal(), rng.normal()};
    S.row(i) = v.normalized().transpose();
  }
  const ukmd::Hull3 h = ukmd::convex_hull_3d(S);
  CHECK(h.vertices.size() == 300);
  CHECK(h.faces.size() == 2 * 300 - 4);
  ukmd::PointsD flat(50, 3);
  for (int i = 0; i < 50; ++i) flat.row(i) << rng.uniform(), rng.uniform(), 0.25;
  CHECK(ukmd::convex_hull_3d(flat).empty());
  CHECK(ukmd::convex_hull_3d(ukmd::PointsD(3, 3).setRandom()).empty());
  CHECK(ukmd::convex_hull_3d(ukmd::PointsD(0, 3)).empty());
}

// Samples of flat box faces put many points within rounding of one plane; an eye barely
// above such a region can lie beyond a horizon edge, and a cone face built there turns inward
// and swallows the hull (seen as points 0.65 outside it, on an input differing from another in
// the last bits). Each sample set is tried as is and jittered by a few float ulps.
TEST_CASE("convex_hull_3d holds every point of box-surface samples, also jittered in the last bits") {
  ukmd::Rng rng(5);
  for (int trial = 0; trial < 24; ++trial) {
    CAPTURE(trial);
    const Box b = random_box(rng);
    const ukmd::PointsD X0 = ukmd::sample_surface(sampling_mesh(b), 2048, rng).cast<double>();
    for (int jitter = 0; jitter < 2; ++jitter) {
      ukmd::PointsD X = X0;
      if (jitter)
        for (Eigen::Index i = 0; i < X.rows(); ++i)
          for (int d = 0; d < 3; ++d) X(i, d) *= 1 + 2e-7 * rng.uniform(-1, 1);
      const ukmd::Hull3 h = ukmd::convex_hull_3d(X);
      REQUIRE(!h.empty());
      const double worst = farthest_outside(X, h);
      // A folded cone put points 65 % of the smallest half extent outside; what thick-plane
      // reassignment leaves (convex_hull.h) stays under 3 % of it (measured: at most 1.5 %).
      CHECK(worst < 0.03 * double(b.z.minCoeff()));
    }
  }
}

TEST_CASE("convex_hull_2d and min_area_rect") {
  Eigen::Matrix<double, Eigen::Dynamic, 2> P(9, 2);
  P << 0, 0, 1, 0, 2, 0, 2, 1, 2, 2, 1, 2, 0, 2, 0, 1, 1, 1;  // square with edge midpoints
  const std::vector<int32_t> h = ukmd::convex_hull_2d(P);
  CHECK(h == std::vector<int32_t>{0, 2, 4, 6});  // CCW, collinear points dropped
  // A rotated 3 x 1 rectangle's corners plus interior points.
  const double th = 0.3;
  const Eigen::Vector2d u(std::cos(th), std::sin(th)), v(-u.y(), u.x());
  Eigen::Matrix<double, Eigen::Dynamic, 2> Q(6, 2);
  Q.row(0) = 1.5 * u + 0.5 * v;
  Q.row(1) = -1.5 * u + 0.5 * v;
  Q.row(2) = -1.5 * u - 0.5 * v;
  Q.row(3) = 1.5 * u - 0.5 * v;
  Q.row(4) = 0.2 * u;
  Q.row(5) = -0.3 * v;
  Q.rowwise() += Eigen::RowVector2d(4, -2);
  ukmd::Rect2 rect;
  REQUIRE(ukmd::min_area_rect(Q, rect));
  CHECK(4 * rect.half.prod() == doctest::Approx(3.0));
  CHECK(std::max(std::abs(rect.axis0.dot(u)), std::abs(rect.axis0.dot(v))) == doctest::Approx(1.0));
  CHECK(rect.centre.x() == doctest::Approx(4.0));
  CHECK(rect.centre.y() == doctest::Approx(-2.0));
  Eigen::Matrix<double, Eigen::Dynamic, 2> line(3, 2);
  line << 0, 0, 1, 1, 2, 2;
  CHECK_FALSE(ukmd::min_area_rect(line, rect));
}

TEST_CASE("min_volume_box recovers random rotated boxes from surface samples") {
  ukmd::Rng rng(42);
  for (int trial = 0; trial < 8; ++trial) {
    CAPTURE(trial);
    Box truth;
    truth.R = random_rotation(rng);
    truth.c = Vec3f{float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2))};
    truth.z = Vec3f{float(rng.uniform(0.05, 1)), float(rng.uniform(0.05, 1)), float(rng.uniform(0.05, 1))};
    const Points X = ukmd::sample_surface(sampling_mesh(truth), 1024, rng);
    const Box b = ukmd::min_volume_box(X);
    check_frame(b);
    CHECK(b.z[0] <= b.z[1]);
    CHECK(b.z[1] <= b.z[2]);
    CHECK(ukmd::box_volume(b) == doctest::Approx(ukmd::box_volume(truth)).epsilon(0.03));
    CHECK(all_inside(b, X, 1e-5f));
    CHECK((b.c - truth.c).norm() < 0.02f * truth.z.maxCoeff());
    // The smallest axis matches the truth's smallest axis (up to sign) when it is distinct.
    Eigen::Index lo;
    truth.z.minCoeff(&lo);
    Vec3f zs = truth.z;
    std::sort(zs.data(), zs.data() + 3);
    if (zs[1] > 1.2f * zs[0]) CHECK(std::abs(b.R.col(0).dot(truth.R.col(lo))) > 0.99f);
  }
}

TEST_CASE("y_aligned_box: rotation about +Y only, long horizontal axis first") {
  ukmd::Rng rng(7);
  for (int trial = 0; trial < 5; ++trial) {
    CAPTURE(trial);
    Box truth;
    const float phi = float(rng.uniform(-3.1, 3.1));
    truth.R = Eigen::AngleAxisf(phi, Vec3f::UnitY()).toRotationMatrix();
    truth.c = Vec3f{float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1))};
    truth.z = Vec3f{float(rng.uniform(0.6, 1)), float(rng.uniform(0.1, 2)), float(rng.uniform(0.1, 0.5))};
    const Points X = ukmd::sample_surface(sampling_mesh(truth), 1024, rng);
    const Box b = ukmd::y_aligned_box(X);
    check_frame(b);
    CHECK((b.R.col(1) - Vec3f::UnitY()).norm() < 1e-6f);
    CHECK(b.z[0] >= b.z[2]);
    CHECK(std::abs(b.R.col(0).dot(truth.R.col(0))) > 0.999f);
    CHECK((b.z - truth.z).cwiseAbs().maxCoeff() < 0.02f);
    CHECK((b.c - truth.c).norm() < 0.02f);
    CHECK(all_inside(b, X, 1e-5f));
  }
  // A tilted cloud still gets a Y-aligned frame containing it.
  Box tilted;
  tilted.R = random_rotation(rng);
  tilted.z = Vec3f(0.3f, 0.5f, 0.9f);
  const Points T = ukmd::sample_surface(sampling_mesh(tilted), 512, rng);
  const Box bt = ukmd::y_aligned_box(T);
  CHECK((bt.R.col(1) - Vec3f::UnitY()).norm() < 1e-6f);
  CHECK(all_inside(bt, T, 1e-5f));
}

TEST_CASE("degenerate clouds fall back to PCA without crashing") {
  ukmd::Rng rng(3);
  const ukmd::Mat3f Rot = random_rotation(rng);
  Points flat(200, 3), line(50, 3);
  for (int i = 0; i < 200; ++i)
    flat.row(i) = (Rot * Vec3f{float(rng.uniform(-1, 1)), float(rng.uniform(-0.5, 0.5)), 0}).transpose();
  for (int i = 0; i < 50; ++i) line.row(i) = (Rot * Vec3f(float(rng.uniform(-1, 1)), 0, 0)).transpose();
  Points one(1, 3), two(2, 3), three(3, 3), dup(10, 3);
  one << 1, 2, 3;
  two << 0, 0, 0, 1, 1, 1;
  three << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  dup.rowwise() = Eigen::RowVector3f(0.5f, 0.5f, 0.5f);
  for (const Points* X : {&flat, &line, &one, &two, &three, &dup}) {
    CAPTURE(X->rows());
    for (const Box& b : {ukmd::min_volume_box(*X), ukmd::y_aligned_box(*X), ukmd::pca_box(*X)}) check_frame(b);
  }
  const Box bf = ukmd::min_volume_box(flat);
  CHECK(bf.z[0] == ukmd::kMinHalfExtent);  // the plane normal, clamped
  CHECK(std::abs(bf.R.col(0).dot(Rot.col(2))) > 0.999f);
  CHECK(std::abs(bf.R.col(2).dot(Rot.col(0))) > 0.99f);  // longest along the long side
  const Box pb = ukmd::pca_box(one);
  CHECK(pb.c == Vec3f(1, 2, 3));
  CHECK(pb.z == Vec3f::Constant(ukmd::kMinHalfExtent));
  // A vertical panel: flat in the (x, z) projection, so the Y-aligned fit uses PCA.
  Points panel(100, 3);
  for (int i = 0; i < 100; ++i) panel.row(i) << float(rng.uniform()), float(rng.uniform()), 0.25f;
  check_frame(ukmd::y_aligned_box(panel));
  Points bad = flat;
  bad(3, 1) = std::nanf("");
  CHECK_THROWS_AS(ukmd::min_volume_box(bad), std::invalid_argument);
  CHECK_THROWS_AS(ukmd::min_volume_box(Points(0, 3)), std::invalid_argument);
}

TEST_CASE("pca_box: mean centre, ascending extents") {
  ukmd::Rng rng(4);
  Points X(2000, 3);
  for (int i = 0; i < X.rows(); ++i)
    X.row(i) << float(0.1 * rng.normal()), float(3 * rng.normal()), float(rng.normal());
  const Box b = ukmd::pca_box(X);
  check_frame(b);
  CHECK((b.c - X.colwise().mean().transpose()).norm() < 1e-5f);
  CHECK(b.z[0] < b.z[1]);
  CHECK(b.z[1] < b.z[2]);
  CHECK(std::abs(b.R.col(2).y()) > 0.99f);
  CHECK(std::abs(b.R.col(0).x()) > 0.99f);
}

TEST_CASE("principal_axes: the mean, ascending variances and their directions") {
  // Four points +-(2, 0, 0), +-(0, 1, 0) about (1, 1, 1): variances 2, 0.5, 0 along x, y, z.
  Points X(4, 3);
  X << 3, 1, 1, -1, 1, 1, 1, 2, 1, 1, 0, 1;
  const ukmd::PrincipalAxes pa = ukmd::principal_axes(X);
  CHECK((pa.mean - ukmd::Vec3d(1, 1, 1)).norm() < 1e-12);
  CHECK(pa.values[0] == doctest::Approx(0.0).epsilon(1e-12));
  CHECK(pa.values[1] == doctest::Approx(0.5));
  CHECK(pa.values[2] == doctest::Approx(2.0));
  CHECK(std::abs(pa.vectors.col(2).x()) == doctest::Approx(1.0));
  CHECK(std::abs(pa.vectors.col(1).y()) == doctest::Approx(1.0));
}

TEST_CASE("face centres, corners and point-in-box tests") {
  Box b;
  b.R = Eigen::AngleAxisf(0.5f, Vec3f::UnitZ()).toRotationMatrix();
  b.c = Vec3f(1, 2, 3);
  b.z = Vec3f(0.1f, 0.2f, 0.3f);
  const auto F = ukmd::box_face_centers(b);
  for (int a = 0; a < 3; ++a) {
    CHECK((F.row(2 * a).transpose() - (b.c - b.z[a] * b.R.col(a))).norm() < 1e-6f);
    CHECK((F.row(2 * a + 1).transpose() - (b.c + b.z[a] * b.R.col(a))).norm() < 1e-6f);
  }
  const auto C = ukmd::box_corners(b);
  for (int k = 0; k < 8; ++k) {
    const Vec3f local = b.R.transpose() * (C.row(k).transpose() - b.c);
    for (int a = 0; a < 3; ++a) CHECK(local[a] == doctest::Approx((k >> a & 1) ? b.z[a] : -b.z[a]).epsilon(1e-5));
  }
  CHECK(ukmd::in_box(b, b.c));
  CHECK_FALSE(ukmd::in_box(b, b.c + 0.11f * b.R.col(0)));
  CHECK(ukmd::in_box(b, b.c + 0.1005f * b.R.col(0), 0.001f));  // the §2 tolerance
  CHECK_FALSE(ukmd::in_box(b, b.c + 0.1015f * b.R.col(0), 0.001f));
  Points X(3, 3);
  X.row(0) = b.c.transpose();
  X.row(1) = (b.c + Vec3f(5, 0, 0)).transpose();
  X.row(2) = (b.c + 0.25f * b.R.col(2)).transpose();
  CHECK(ukmd::points_in_box(b, X) == std::vector<int32_t>{0, 2});
  CHECK(ukmd::box_volume(b) == doctest::Approx(8 * 0.1 * 0.2 * 0.3));
}

TEST_CASE("convex_hull_3d stays a closed manifold on float samples of rotated boxes") {
  ukmd::Rng rng(11);
  for (int trial = 0; trial < 6; ++trial) {
    CAPTURE(trial);
    const Box b = random_box(rng);
    const ukmd::PointsD X = ukmd::sample_surface(sampling_mesh(b), 2048, rng).cast<double>();
    const ukmd::Hull3 h = ukmd::convex_hull_3d(X);
    REQUIRE(!h.empty());
    std::set<std::pair<int, int>> edges;
    for (const auto& f : h.faces)
      for (int e = 0; e < 3; ++e) CHECK(edges.insert({f[e], f[(e + 1) % 3]}).second);
    for (const auto& [u, v] : edges) CHECK(edges.count({v, u}) == 1);
    CHECK(h.vertices.size() + h.faces.size() - edges.size() / 2 == 2);
    // Near-coplanar float input: thick-plane reassignment can leave a point slightly outside
    // an old face (a known limit, see convex_hull.h); bound it well below the box sizes.
    const double eps = 1e-6 * (X.cwiseAbs().maxCoeff() + 2);
    const double worst = farthest_outside(X, h);
    CHECK(worst < 300 * eps);
  }
}

TEST_CASE("nearest_box_axis: the column nearest either sense, whatever the half-extents") {
  ukmd::Box door;  // a flat box turned about up, its thin axis the third column
  door.R = Eigen::AngleAxisf(0.7f, Eigen::Vector3f::UnitY()).toRotationMatrix();
  door.c = ukmd::Vec3f(0.2f, 0.5f, -0.1f);
  door.z = ukmd::Vec3f(0.5f, 0.4f, 0.02f);
  const ukmd::Vec3f normal = door.R.col(2), edge = door.R.col(0), up = door.R.col(1);
  const auto toward = [](const ukmd::Vec3f& a, const ukmd::Vec3f& b, double degrees) {
    const double r = degrees * 3.14159265358979323846 / 180.0;
    return ukmd::Vec3f(a * float(std::cos(r)) + b * float(std::sin(r)));
  };
  CHECK(ukmd::nearest_box_axis(-normal, door) == 2);
  CHECK(ukmd::nearest_box_axis(toward(edge, up, 30.0), door) == 0);
  CHECK(ukmd::nearest_box_axis(toward(edge, up, 60.0) * 3.0f, door) == 1);
}
