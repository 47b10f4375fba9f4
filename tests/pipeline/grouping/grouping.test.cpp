// §3 rigid alignment: the fused backward against central differences (double), recovery of a
// known rigid motion, and cluster ordering with ties.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <span>
#include <vector>

#include "ukmd/engine/rng.h"
#include "ukmd/pipeline/grouping/grouping.h"

using namespace ukmd;
using namespace ukmd::pipeline;

namespace {
PointsD random_cloud(int n, Rng& rng, double sx, double sy, double sz, double ox) {
  PointsD P(n, 3);
  for (int i = 0; i < n; ++i)
    P.row(i) << ox + sx * rng.uniform(-1, 1), sy * rng.uniform(-1, 1), sz * rng.uniform(-1, 1);
  return P;
}
}  // namespace

TEST_CASE("rigid_align_loss: gradient matches central differences") {
  Rng rng(3);
  const PointsD Ms = random_cloud(13, rng, 0.3, 0.5, 0.1, 0.4), Bs = random_cloud(11, rng, 0.6, 0.4, 0.3, -0.2);
  const PointsD Mt = random_cloud(12, rng, 0.35, 0.45, 0.1, 0.3), Bt = random_cloud(10, rng, 0.5, 0.4, 0.3, -0.1);
  RigidPair<double> pair{&Ms, &Bs, &Mt, &Bt, 1.7, 0.9};
  std::array<double, kRigidParams> x = {0.05, -0.02, 0.03, 0.9, 0.2, -0.3, 0.1, 0.04, 0.01, -0.06, 0.7};
  std::array<double, kRigidParams> g{};
  rigid_align_loss<double>(x, pair, &g);
  const double eps = 1e-6;
  for (int k = 0; k < kRigidParams; ++k) {
    CAPTURE(k);
    auto xp = x, xm = x;
    xp[size_t(k)] += eps;
    xm[size_t(k)] -= eps;
    const double fd =
        (rigid_align_loss<double>(xp, pair, nullptr) - rigid_align_loss<double>(xm, pair, nullptr)) / (2 * eps);
    CHECK(std::abs(fd - g[size_t(k)]) <= 1e-6 * std::max(1.0, std::abs(fd)));
  }
}

TEST_CASE("align_pair recovers a rigid motion of the joint about +Y") {
  Rng rng(5);
  const PointsD Md = random_cloud(96, rng, 0.3, 0.5, 0.05, 0.4), Bd = random_cloud(96, rng, 0.6, 0.4, 0.3, -0.2);
  Points Ms = Md.cast<float>(), Bs = Bd.cast<float>();
  // Target = source rotated by 0.3 rad about +Y through the origin and shifted.
  const double a = 0.3;
  Eigen::Matrix3f Ry;
  Ry << float(std::cos(a)), 0, float(std::sin(a)), 0, 1, 0, float(-std::sin(a)), 0, float(std::cos(a));
  const Eigen::RowVector3f sh(0.05f, 0.0f, -0.04f);
  Points Mt = (Ms * Ry.transpose()).rowwise() + sh, Bt = (Bs * Ry.transpose()).rowwise() + sh;
  RigidPair<float> pair{&Ms, &Bs, &Mt, &Bt, 1.0f, 1.0f};
  std::array<float, kRigidParams> x0{};
  x0[3] = 1;
  const double l0 = rigid_align_loss<float>(x0, pair, nullptr);
  GroupingConfig cfg;
  cfg.epochs = 300;
  cfg.lr = 0.01;
  const double l = align_pair(pair, cfg);
  CHECK(l < 0.05 * l0);
  CHECK(l < 2e-3);
}

TEST_CASE("rigid_align_loss: clouds kept in space order between evaluations give the same bits") {
  Rng rng(9);
  // 1024 points each, so the kept clouds are ordered (NearestCloud::order_by_space's 512)
  const Points Ms = random_cloud(1024, rng, 0.3, 0.5, 0.1, 0.4).cast<float>();
  const Points Bs = random_cloud(1100, rng, 0.6, 0.4, 0.3, -0.2).cast<float>();
  const Points Mt = random_cloud(1024, rng, 0.35, 0.45, 0.1, 0.3).cast<float>();
  const Points Bt = random_cloud(1030, rng, 0.5, 0.4, 0.3, -0.1).cast<float>();
  RigidPair<float> pair{&Ms, &Bs, &Mt, &Bt, 1.7f, 0.9f};
  RigidWork work;
  std::array<float, kRigidParams> x{};
  x[3] = 1;
  for (int step = 0; step < 6; ++step) {  // a path of poses, each evaluated with and without work
    CAPTURE(step);
    std::array<float, kRigidParams> g0{}, g1{};
    const float l0 = rigid_align_loss<float>(x, pair, &g0);
    const float l1 = rigid_align_loss<float>(x, pair, &g1, &work);
    CHECK(l1 == l0);
    CHECK(g1 == g0);
    x[0] += 0.03f, x[4] += 0.1f, x[8] -= 0.02f, x[10] += 0.4f;
  }
  CHECK(work.ordered);
  CHECK(work.moving[0].index.size() == 1024);  // the moved source cloud was ordered and kept
  CHECK(work.base[1].index.size() == 1030);
}

TEST_CASE("clusters_from_distance: ascending, self excluded, ties to the lower index") {
  // 4 joints, row-major D.
  const std::vector<double> D = {0, 5, 1, 1,  //
                                 2, 0, 2, 9,  //
                                 3, 1, 0, 1,  //
                                 4, 4, 4, 0};
  const auto c = clusters_from_distance(D, 4, 2);
  CHECK(c[0] == std::vector<int32_t>{2, 3});
  CHECK(c[1] == std::vector<int32_t>{0, 2});
  CHECK(c[2] == std::vector<int32_t>{1, 3});
  CHECK(c[3] == std::vector<int32_t>{0, 1});
}

namespace {
// n joints of boxes of varied proportions: a moving box beside a base box, 48 points each.
std::vector<Joint> toy_joints(int n, Rng& rng) {
  std::vector<Joint> js(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    Joint& j = js[size_t(i)];
    const double sx = 0.1 + 0.3 * rng.uniform(), sy = 0.1 + 0.3 * rng.uniform(), sz = 0.02 + 0.1 * rng.uniform();
    j.mov_pc = random_cloud(48, rng, sx, sy, sz, 0.5).cast<float>();
    j.base_pc = random_cloud(48, rng, 0.4, 0.4, 0.3, -0.2).cast<float>();
    j.mov_box.z = Vec3f(float(sz), float(sy), float(sx));
    j.base_box.z = Vec3f(0.3f, 0.4f, 0.4f);
    j.mov_comp_count = j.base_comp_count = 1;
    j.index = i;
  }
  return js;
}

GroupingConfig toy_grouping_config() {
  GroupingConfig c;
  c.points = 48;
  c.restarts = 2;
  c.epochs = 40;
  c.lr = 0.02;
  c.cluster_size = 3;
  c.candidate_points = 16;
  return c;
}
}  // namespace

TEST_CASE("grouping pruning: candidates by the coarse pass, their full alignments unchanged, the rest left out") {
  Rng rng(11);
  const int n = 10;
  const std::vector<Joint> js = toy_joints(n, rng);
  GroupingConfig full_cfg = toy_grouping_config();
  const Grouping full = compute_grouping(js, full_cfg);
  REQUIRE(full.distance.size() == size_t(n * n));

  SUBCASE("a share of the pairs gives the values the whole does") {
    const std::vector<int64_t> all = grouping_pairs(full_cfg, n);
    REQUIRE(all.size() == size_t(n * n));  // without pruning: every ordered pair, s = t included
    const auto half = std::span(all).subspan(0, all.size() / 2), rest = std::span(all).subspan(all.size() / 2);
    std::vector<double> d = grouping_distances(js, full_cfg, half);
    const std::vector<double> d2 = grouping_distances(js, full_cfg, rest);
    d.insert(d.end(), d2.begin(), d2.end());
    CHECK(d == full.distance);
  }
  SUBCASE("candidates >= n - 1: no pruning, the same grouping") {
    GroupingConfig c = full_cfg;
    c.candidates = n - 1;
    CHECK_FALSE(grouping_prunes(c, n));
    const Grouping g = compute_grouping(js, c);
    CHECK(g.distance == full.distance);
    CHECK(g.clusters == full.clusters);
  }
  SUBCASE("pruned: m candidates per source, the m best by the coarse pass") {
    GroupingConfig c = full_cfg;
    c.candidates = 4;
    REQUIRE(grouping_prunes(c, n));
    const Grouping g = compute_grouping(js, c);
    const std::vector<int64_t> off = grouping_pairs(c, n);
    CHECK(off.size() == size_t(n * (n - 1)));
    const std::vector<double> coarse = grouping_distances(js, coarse_grouping_config(c), off);
    const std::vector<double> C = distance_matrix(n, off, coarse);
    for (int s = 0; s < n; ++s) {
      CAPTURE(s);
      std::vector<int> aligned;
      double worst_in = -1, best_out = kNotAligned;
      for (int t = 0; t < n; ++t) {
        const double d = g.distance[size_t(s * n + t)];
        if (d == kNotAligned) {
          if (t != s) best_out = std::min(best_out, C[size_t(s * n + t)]);
          continue;
        }
        aligned.push_back(t);
        CHECK(d == full.distance[size_t(s * n + t)]);  // the same full alignment, bit for bit
        worst_in = std::max(worst_in, C[size_t(s * n + t)]);
      }
      CHECK(aligned.size() == 4);
      CHECK(std::find(aligned.begin(), aligned.end(), s) == aligned.end());
      CHECK(worst_in <= best_out);
      for (int32_t t : g.clusters[size_t(s)]) CHECK(std::find(aligned.begin(), aligned.end(), t) != aligned.end());
      // where the full clusters lie among the candidates, pruning keeps them exactly
      const auto& fc = full.clusters[size_t(s)];
      if (std::all_of(fc.begin(), fc.end(), [&](int32_t t) { return g.distance[size_t(s * n + t)] != kNotAligned; }))
        CHECK(g.clusters[size_t(s)] == fc);
    }
  }
}
