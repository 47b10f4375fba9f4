#include <doctest/doctest.h>

#include <algorithm>
#include <limits>
#include <vector>

#include "ukmd/engine/kdtree.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/rng.h"

using ukmd::Points;
using ukmd::Vec3f;

namespace {

Points random_points(ukmd::Rng& rng, int n, float scale = 1.0f) {
  Points X(n, 3);
  for (int i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) X(i, d) = scale * float(rng.uniform(-1, 1));
  return X;
}

// Squared distance in the same float arithmetic as nanoflann's L2_Simple_Adaptor.
float sq(const Points& X, int i, const Vec3f& q) {
  float s = 0;
  for (int d = 0; d < 3; ++d) {
    const float t = X(i, d) - q[d];
    s += t * t;
  }
  return s;
}

std::vector<std::pair<float, int>> brute(const Points& X, const Vec3f& q) {
  std::vector<std::pair<float, int>> all;
  for (int i = 0; i < X.rows(); ++i) all.push_back({sq(X, i, q), i});
  std::sort(all.begin(), all.end());
  return all;
}

}  // namespace

TEST_CASE("KdTree nearest, knn and radius agree with brute force") {
  ukmd::Rng rng(17);
  const Points X = random_points(rng, 3000);
  const Points Q = random_points(rng, 150, 1.2f);
  const ukmd::KdTree tree(X);
  CHECK(tree.size() == 3000);
  CHECK(&tree.points() == &X);  // indexed in place, not copied
  std::vector<ukmd::Neighbor> hits;
  for (int qi = 0; qi < Q.rows(); ++qi) {
    CAPTURE(qi);
    const Vec3f q = Q.row(qi).transpose();
    const auto all = brute(X, q);
    const ukmd::Neighbor nb = tree.nearest(q);
    CHECK(nb.sq_dist == all[0].first);
    CHECK(sq(X, nb.index, q) == all[0].first);
    const auto k = tree.knn(q, 9);
    REQUIRE(k.size() == 9);
    for (int j = 0; j < 9; ++j) CHECK(k[size_t(j)].sq_dist == all[size_t(j)].first);
    const float r = 0.15f;
    tree.radius(q, r, hits);
    size_t expect = 0;
    while (expect < all.size() && all[expect].first < r * r) ++expect;
    REQUIRE(hits.size() == expect);
    for (size_t j = 0; j < expect; ++j) {
      CHECK(hits[j].sq_dist == all[j].first);
      CHECK(hits[j].index == all[j].second);  // sorted, ties by index: same order as brute
    }
  }
}

TEST_CASE("KdTree batch and concurrent queries equal serial ones") {
  ukmd::Rng rng(5);
  const Points X = random_points(rng, 2000);
  const Points Q = random_points(rng, 1000);
  const ukmd::KdTree tree(X);
  Eigen::VectorXi idx;
  Eigen::VectorXf sqd;
  tree.nearest(Q, idx, sqd);
  std::vector<int> counts(size_t(Q.rows()));
  ukmd::parallel_for(0, Q.rows(),
                     [&](int64_t i) { counts[size_t(i)] = int(tree.radius(Q.row(i).transpose(), 0.2f).size()); });
  for (int i = 0; i < Q.rows(); ++i) {
    const ukmd::Neighbor nb = tree.nearest(Q.row(i).transpose());
    CHECK(idx[i] == nb.index);
    CHECK(sqd[i] == nb.sq_dist);
    CHECK(counts[size_t(i)] == int(tree.radius(Q.row(i).transpose(), 0.2f, false).size()));
  }
}

TEST_CASE("KdTree edge cases: empty, k > size, duplicates, move") {
  const Points empty(0, 3);
  const ukmd::KdTree te(empty);
  CHECK(te.nearest(Vec3f::Zero()).index == -1);
  CHECK(te.knn(Vec3f::Zero(), 3).empty());
  CHECK(te.radius(Vec3f::Zero(), 1.0f).empty());
  Points X(4, 3);
  X << 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0;
  ukmd::KdTree t(X, 1);
  const auto k = t.knn(Vec3f(0, 0, 0), 10);
  REQUIRE(k.size() == 4);
  CHECK(k[0].sq_dist == 0.0f);
  CHECK(k[1].sq_dist == 0.0f);
  CHECK(k[3].sq_dist == 4.0f);
  const auto r = t.radius(Vec3f(0, 0, 0), 1.0f);  // strict: the point at distance 1 is out
  REQUIRE(r.size() == 2);
  CHECK(r[0].index == 0);
  CHECK(r[1].index == 1);
  ukmd::KdTree moved = std::move(t);
  CHECK(moved.nearest(Vec3f(0.9f, 0, 0)).index == 2);
  CHECK_THROWS_AS(moved.radius(Vec3f::Zero(), -1.0f), std::invalid_argument);
}
