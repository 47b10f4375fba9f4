#include <doctest/doctest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/rng.h"
#include "ukmd/engine/sampling.h"

using ukmd::Mesh;

namespace {
// Triangle T0 (area 1/2) in z = 0, a degenerate triangle, and T1 (area 3/2) in z = 5.
Mesh two_triangles() {
  return ukmd::parse_obj(
      "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
      "v 0 0 5\nv 3 0 5\nv 0 1 5\n"
      "v 9 9 9\n"
      "f 1 2 3\nf 7 7 1\nf 4 5 6\n");
}
}  // namespace

TEST_CASE("sample_surface is deterministic given the Rng state") {
  const Mesh m = two_triangles();
  ukmd::Rng a(11), b(11), c(12);
  const ukmd::Points pa = ukmd::sample_surface(m, 500, a);
  const ukmd::Points pb = ukmd::sample_surface(m, 500, b);
  const ukmd::Points pc = ukmd::sample_surface(m, 500, c);
  CHECK(pa == pb);
  CHECK(pa != pc);
}

TEST_CASE("sample_surface weights triangles by area and never picks a degenerate one") {
  const Mesh m = two_triangles();
  ukmd::Rng rng(3);
  std::vector<int32_t> face;
  const int n = 20000;
  const ukmd::Points P = ukmd::sample_surface(m, n, rng, &face);
  REQUIRE(face.size() == size_t(n));
  int on_t1 = 0;
  for (int i = 0; i < n; ++i) {
    CHECK(face[i] != 1);
    if (face[i] == 2) {
      ++on_t1;
      CHECK(P(i, 2) == doctest::Approx(5.0));
    } else {
      CHECK(P(i, 2) == 0.0f);
    }
  }
  // Expected 3/4; the binomial standard deviation is ~0.003.
  CHECK(double(on_t1) / n == doctest::Approx(0.75).epsilon(0.02));
}

TEST_CASE("samples are uniform inside a triangle (sqrt trick)") {
  const Mesh m = ukmd::parse_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  ukmd::Rng rng(5);
  const int n = 20000;
  const ukmd::Points P = ukmd::sample_surface(m, n, rng);
  int near_corner = 0;
  for (int i = 0; i < n; ++i) {
    REQUIRE(P(i, 0) >= 0);
    REQUIRE(P(i, 1) >= 0);
    REQUIRE(P(i, 0) + P(i, 1) <= 1.0f + 1e-6f);
    if (P(i, 0) + P(i, 1) < 0.5f) ++near_corner;  // a quarter of the area
  }
  CHECK(double(near_corner) / n == doctest::Approx(0.25).epsilon(0.05));
  CHECK(P.col(0).mean() == doctest::Approx(1.0 / 3).epsilon(0.02));
  CHECK(P.col(1).mean() == doctest::Approx(1.0 / 3).epsilon(0.02));
}

TEST_CASE("a mesh with zero total area is a clear error") {
  ukmd::Rng rng(1);
  const Mesh flat = ukmd::parse_obj("v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\n");
  try {
    (void)ukmd::sample_surface(flat, 10, rng);
    FAIL("no exception");
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find("zero total surface area") != std::string::npos);
  }
  CHECK_THROWS_AS(ukmd::sample_surface(Mesh{}, 1, rng), std::invalid_argument);
  CHECK(ukmd::sample_surface(flat, 0, rng).rows() == 0);
}

TEST_CASE("resample_with_replacement draws rows of the input") {
  ukmd::Points X(3, 3);
  X << 0, 0, 0, 1, 1, 1, 2, 2, 2;
  ukmd::Rng rng(9);
  const ukmd::Points R = ukmd::resample_with_replacement(X, 300, rng);
  std::vector<int> count(3, 0);
  for (int i = 0; i < R.rows(); ++i) {
    const int k = int(R(i, 0));
    REQUIRE(R.row(i) == X.row(k));
    ++count[k];
  }
  for (int c : count) CHECK(c > 50);
  CHECK_THROWS_AS(ukmd::resample_with_replacement(ukmd::Points(0, 3), 1, rng), std::invalid_argument);
}
