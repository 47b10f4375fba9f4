// §3 rigid alignment: the fused backward against central differences (double), recovery of a
// known rigid motion, and cluster ordering with ties.
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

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
