#include <doctest/doctest.h>

#include <vector>

#include "ukmd/engine/components.h"
#include "ukmd/engine/rng.h"

using ukmd::Points;

TEST_CASE("point_components separates clusters with deterministic labels") {
  ukmd::Rng rng(8);
  const ukmd::Vec3f centres[3] = {{5, 0, 0}, {0, 0, 0}, {0, 5, 0}};
  const int n = 600;
  Points X(n, 3);
  std::vector<int> truth(n);
  for (int i = 0; i < n; ++i) {
    truth[size_t(i)] = int(rng.below(3));  // interleaved order
    ukmd::Vec3f p;
    do {
      p = ukmd::Vec3f{float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1))};
    } while (p.norm() > 1);
    X.row(i) = (centres[truth[size_t(i)]] + 0.5f * p).transpose();
  }
  const ukmd::Components c = ukmd::point_components(X, 0.5f);
  REQUIRE(c.count == 3);
  // Same partition as the truth, labels numbered by first appearance.
  std::vector<int> map(3, -1);
  int next = 0;
  for (int i = 0; i < n; ++i) {
    int& m = map[size_t(truth[size_t(i)])];
    if (m < 0) m = next++;
    CHECK(c.label[size_t(i)] == m);
  }
  CHECK(c.label[0] == 0);
  CHECK(ukmd::count_point_components(X) == 3);  // tau = 0.2 x max OBB half-extent, under 1
}

TEST_CASE("point_components threshold is strict and transitive along a chain") {
  Points X(10, 3);
  for (int i = 0; i < 10; ++i) X.row(i) << 0.25f * float(9 - i), 0, 0;  // exact in float
  CHECK(ukmd::point_components(X, 0.26f).count == 1);
  CHECK(ukmd::point_components(X, 0.25f).count == 10);  // |xi - xj| < 0.25 never holds
  const ukmd::Components single = ukmd::point_components(X, 0.0f);
  for (int i = 0; i < 10; ++i) CHECK(single.label[size_t(i)] == i);
  CHECK(ukmd::point_components(Points(0, 3), 1.0f).count == 0);
}
