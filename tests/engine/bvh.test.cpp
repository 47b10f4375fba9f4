#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Geometry>

#include "ukmd/engine/bvh.h"
#include "ukmd/engine/kdtree.h"
#include "ukmd/engine/mesh.h"
#include "ukmd/engine/rng.h"
#include "ukmd/engine/sampling.h"

using ukmd::Mesh;
using ukmd::Points;
using ukmd::Vec3f;

namespace {

Mesh unit_cube() {
  return ukmd::parse_obj(
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
      "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n");
}

// A soup of random small triangles in [-1, 1]^3, including a few degenerate ones.
Mesh triangle_soup(ukmd::Rng& rng, int nf) {
  Mesh m;
  m.V.resize(3 * nf, 3);
  m.F.resize(nf, 3);
  for (int f = 0; f < nf; ++f) {
    const Vec3f c{float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1))};
    for (int k = 0; k < 3; ++k) {
      const Vec3f d{float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.1, 0.1))};
      m.V.row(3 * f + k) = (c + d).transpose();
      m.F(f, k) = 3 * f + k;
    }
    if (f % 50 == 0) m.V.row(3 * f + 2) = 0.5f * (m.V.row(3 * f) + m.V.row(3 * f + 1));  // collinear
    if (f % 77 == 0) m.V.row(3 * f + 1) = m.V.row(3 * f + 2) = m.V.row(3 * f);           // a point
  }
  return m;
}

ukmd::ClosestPoint brute_closest(const Mesh& m, const Vec3f& p) {
  ukmd::ClosestPoint best;
  for (int f = 0; f < m.F.rows(); ++f) {
    const Vec3f c = ukmd::closest_point_on_triangle(p, m.V.row(m.F(f, 0)), m.V.row(m.F(f, 1)), m.V.row(m.F(f, 2)));
    const float sq = (c - p).squaredNorm();
    if (sq < best.sq_dist) best = {sq, f, c};
  }
  return best;
}

}  // namespace

TEST_CASE("closest_point_on_triangle matches dense barycentric search, degenerate ok") {
  ukmd::Rng rng(1);
  const Vec3f a(0, 0, 0), b(1, 0, 0), c(0.3f, 0.8f, 0.1f);
  for (int t = 0; t < 20; ++t) {
    const Vec3f p{float(rng.uniform(-1, 2)), float(rng.uniform(-1, 2)), float(rng.uniform(-1, 1))};
    const float exact = (ukmd::closest_point_on_triangle(p, a, b, c) - p).norm();
    float dense = std::numeric_limits<float>::infinity();
    const int n = 200;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const Vec3f q = a + (b - a) * (float(i) / n) + (c - a) * (float(j) / n);
        dense = std::min(dense, (q - p).norm());
      }
    CHECK(exact <= dense + 1e-6f);
    CHECK(exact >= dense - 0.01f);
  }
  // Collinear and point triangles.
  CHECK((ukmd::closest_point_on_triangle(Vec3f(0.5f, 1, 0), a, b, Vec3f(2, 0, 0)) - Vec3f(0.5f, 0, 0)).norm() < 1e-6f);
  CHECK((ukmd::closest_point_on_triangle(Vec3f(3, 1, 0), a, a, a) - a).norm() == 0.0f);
}

TEST_CASE("TriangleBvh closest points agree with brute force over all triangles") {
  const ukmd::EmbreeDevice device;
  ukmd::Rng rng(2);
  const Mesh m = triangle_soup(rng, 400);
  const ukmd::TriangleBvh bvh(device, m);
  Points P(300, 3);
  for (int i = 0; i < P.rows(); ++i)
    for (int d = 0; d < 3; ++d) P(i, d) = float(rng.uniform(-1.5, 1.5));
  Eigen::VectorXf sqd;
  Eigen::VectorXi face;
  Points closest;
  bvh.closest_points(P, sqd, face, &closest);
  for (int i = 0; i < P.rows(); ++i) {
    CAPTURE(i);
    const ukmd::ClosestPoint ref = brute_closest(m, P.row(i).transpose());
    CHECK(sqd[i] == doctest::Approx(ref.sq_dist).epsilon(1e-5));
    CHECK((closest.row(i).transpose() - P.row(i).transpose()).squaredNorm() == doctest::Approx(sqd[i]).epsilon(1e-4));
    REQUIRE(face[i] >= 0);
  }
  // A radius limit that excludes everything finds nothing.
  const ukmd::ClosestPoint none = bvh.closest_point(Vec3f(10, 10, 10), 1.0f);
  CHECK(none.face == -1);
  CHECK(std::isinf(none.sq_dist));
  const ukmd::TriangleBvh empty(device, Mesh{});
  CHECK(empty.closest_point(Vec3f::Zero()).face == -1);
  CHECK_FALSE(empty.intersect(Vec3f::Zero(), Vec3f::UnitX()).hit());
  Mesh bad = m;
  bad.F(0, 0) = -1;
  CHECK_THROWS_AS(ukmd::TriangleBvh(device, bad), std::invalid_argument);
}

TEST_CASE("TriangleBvh ray casting on the unit cube") {
  const ukmd::EmbreeDevice device;
  const ukmd::TriangleBvh bvh(device, unit_cube());
  const ukmd::RayHit h = bvh.intersect(Vec3f(0.3f, 0.6f, -1), Vec3f(0, 0, 2));
  REQUIRE(h.hit());
  CHECK(h.t == doctest::Approx(0.5));  // dir is not unit
  CHECK(h.face <= 1);                  // the z = 0 quad
  CHECK(std::abs(h.normal.normalized().z()) == doctest::Approx(1.0));
  CHECK_FALSE(bvh.intersect(Vec3f(2, 2, -1), Vec3f(0, 0, 1)).hit());
  CHECK_FALSE(bvh.intersect(Vec3f(0.5f, 0.5f, -1), Vec3f(0, 0, 1), 0.0f, 0.9f).hit());  // tfar
  const ukmd::RayHit inside = bvh.intersect(Vec3f(0.5f, 0.5f, 0.5f), Vec3f(1, 0, 0));
  CHECK(inside.t == doctest::Approx(0.5));
  Points O(2, 3), D(2, 3);
  O << 0.5f, 0.5f, 5, 0.5f, 0.5f, 5;
  D << 0, 0, -1, 0, 0, 1;
  std::vector<ukmd::RayHit> hits;
  bvh.intersect(O, D, hits);
  REQUIRE(hits.size() == 2);
  CHECK(hits[0].t == doctest::Approx(4.0));
  CHECK_FALSE(hits[1].hit());
}

TEST_CASE("mesh_distance: gap, edge-edge, piercing, touching") {
  const ukmd::EmbreeDevice device;
  Mesh a = unit_cube(), b = unit_cube();
  b.V.col(0).array() += 1.5f;
  CHECK(ukmd::mesh_distance(ukmd::TriangleBvh(device, a), ukmd::TriangleBvh(device, b)).sq_dist ==
        doctest::Approx(0.25));
  b.V.col(0).array() -= 0.5f;  // faces touch
  CHECK(ukmd::mesh_distance(ukmd::TriangleBvh(device, a), ukmd::TriangleBvh(device, b)).sq_dist ==
        doctest::Approx(0.0));
  // Only the interiors of two edges attain the minimum (1, at (0,0,0)-(0,0,1)).
  const Mesh ea = ukmd::parse_obj("v -1 0 0\nv 1 0 0\nv 0 -1 -1\nf 1 2 3\n");
  const Mesh eb = ukmd::parse_obj("v 0 -1 1\nv 0 1 1\nv 1 0 2\nf 1 2 3\n");
  const ukmd::MeshDistance ee = ukmd::mesh_distance(ukmd::TriangleBvh(device, ea), ukmd::TriangleBvh(device, eb));
  CHECK(ee.sq_dist == doctest::Approx(1.0));
  CHECK(ee.face_a == 0);
  CHECK(ee.face_b == 0);
  // An edge of B pierces A's interior; no vertex or edge of either is near the other.
  const Mesh pa = ukmd::parse_obj("v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n");
  const Mesh pb = ukmd::parse_obj("v 0.1 -0.1 -1\nv 0.1 0.1 1\nv -0.1 0 1\nf 1 2 3\n");
  CHECK(ukmd::mesh_distance(ukmd::TriangleBvh(device, pa), ukmd::TriangleBvh(device, pb)).sq_dist == 0.0f);
  const ukmd::TriangleBvh empty(device, Mesh{});
  CHECK(std::isinf(ukmd::mesh_distance(empty, ukmd::TriangleBvh(device, a)).sq_dist));
}

TEST_CASE("mesh_distance is bracketed by dense surface samples on rotated cubes") {
  const ukmd::EmbreeDevice device;
  ukmd::Rng rng(3);
  for (int trial = 0; trial < 3; ++trial) {
    CAPTURE(trial);
    Mesh a = unit_cube(), b = unit_cube();
    const Eigen::Quaternionf q{float(rng.normal()), float(rng.normal()), float(rng.normal()), float(rng.normal())};
    const ukmd::Mat3f R = q.normalized().toRotationMatrix();
    const Vec3f t{float(rng.uniform(1.6, 2.2)), float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5))};
    for (int i = 0; i < b.V.rows(); ++i)
      b.V.row(i) = (R * (b.V.row(i).transpose() - Vec3f::Constant(0.5f)) + t).transpose();
    const float exact =
        std::sqrt(ukmd::mesh_distance(ukmd::TriangleBvh(device, a), ukmd::TriangleBvh(device, b)).sq_dist);
    const Points sa = ukmd::sample_surface(a, 20000, rng), sb = ukmd::sample_surface(b, 20000, rng);
    const ukmd::KdTree tree(sb);
    Eigen::VectorXi idx;
    Eigen::VectorXf sqd;
    tree.nearest(sa, idx, sqd);
    const float sampled = std::sqrt(sqd.minCoeff());
    CHECK(exact <= sampled + 1e-6f);
    CHECK(exact >= sampled - 0.05f);
  }
}
