// The PointNet joint encoder: architecture and initialisation, fused == composed, that it
// learns a toy task with Adam, and permutation invariance over the points.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "ukmd/autodiff/optim.h"
#include "ukmd/engine/rng.h"
#include "ukmd/nn/loss.h"
#include "ukmd/nn/pointnet.h"

using namespace ukmd;

namespace {

std::vector<float> rand_points(int64_t b, int64_t n, uint64_t seed) {
  Rng r(seed);
  std::vector<float> v(b * n * 4);
  for (int64_t i = 0; i < b * n; ++i) {
    for (int k = 0; k < 3; ++k) v[i * 4 + k] = static_cast<float>(r.uniform(-1, 1));
    v[i * 4 + 3] = r.uniform() < 0.5 ? 0.0f : 1.0f;
  }
  return v;
}

nn::PointNetConfig small_config() {
  nn::PointNetConfig c;
  c.point_widths = {16, 32, 64};
  c.head_widths = {32};
  c.out_dim = 3;
  return c;
}

}  // namespace

TEST_CASE("the default encoder is §5.1's JointEncoder") {
  Rng rng(1);
  nn::PointNetEncoder<float> enc({}, rng);
  // conv 4->64->128->512 with BN each, fc 512->256 with BN, out 256->48 (as the peer counts,
  // plus the code variant's BN on conv3).
  const int64_t expect = (4 * 64 + 64) + (64 * 128 + 128) + (128 * 512 + 512) + 2 * (64 + 128 + 512) +
                         (512 * 256 + 256) + 2 * 256 + (256 * 48 + 48);
  CHECK(enc.num_parameters() == expect);
  ad::Tape<float> t;
  std::vector<float> x = rand_points(3, 50, 2);
  ad::Var<float> y = enc(t, t.constant({3, 50, 4}, x.data()), nn::Mode::kTrain);
  CHECK(y.shape() == ad::Shape({3, 48}));
  CHECK(nn::PointNetEncoder<float>::forward_flops({}, 1024) ==
        2.0 * (1024 * (4 * 64 + 64 * 128 + 128 * 512) + 512 * 256 + 256 * 48));

  nn::PointNetConfig paper;
  paper.variant = nn::PointNetVariant::kPaper;
  Rng rng2(1);
  nn::PointNetEncoder<float> enc_paper(paper, rng2);
  CHECK(enc_paper.num_parameters() == expect - 2 * 512);  // no BN on conv3
  std::vector<std::string> names;
  for (const auto& e : enc.state()) names.push_back(e.name);
  CHECK(names.front() == "conv1.weight");
  CHECK(std::find(names.begin(), names.end(), "bn3.running_var") != names.end());
  CHECK(names.back() == "out.bias");
}

TEST_CASE("initialisation is PyTorch's default and reproducible from the seed") {
  Rng a(5), b(5), c(6);
  nn::PointNetEncoder<float> ea({}, a), eb({}, b), ec({}, c);
  auto pa = ea.parameters(), pb = eb.parameters(), pc = ec.parameters();
  bool differs = false;
  for (size_t k = 0; k < pa.size(); ++k) {
    CHECK(pa[k]->value == pb[k]->value);
    differs = differs || pa[k]->value != pc[k]->value;
  }
  CHECK(differs);
  // conv2.weight [128, 64]: U(-1/8, 1/8), mean ~0, var ~ (1/8)^2 / 3.
  const ad::Parameter<float>& w = *pa[4];
  REQUIRE(w.name == "conv2.weight");
  double mean = 0, var = 0, mx = 0;
  for (float v : w.value) mean += v, mx = std::max(mx, double(std::abs(v)));
  mean /= double(w.numel());
  for (float v : w.value) var += (v - mean) * (v - mean);
  var /= double(w.numel());
  CHECK(mx <= 1.0 / 8.0);
  CHECK(mx > 0.99 / 8.0);
  CHECK(std::abs(mean) < 0.005);
  CHECK(var == doctest::Approx(1.0 / 64.0 / 3.0).epsilon(0.05));
  REQUIRE(pa[6]->name == "bn2.weight");
  CHECK(std::all_of(pa[6]->value.begin(), pa[6]->value.end(), [](float v) { return v == 1.0f; }));
}

TEST_CASE("fused and composed encoders compute the same function and gradients") {
  for (const auto variant : {nn::PointNetVariant::kCode, nn::PointNetVariant::kPaper}) {
    nn::PointNetConfig cf;
    cf.variant = variant;
    nn::PointNetConfig cc = cf;
    cc.fused = false;
    Rng r1(3), r2(3);
    nn::PointNetEncoder<float> ef(cf, r1), ec(cc, r2);
    std::vector<float> x = rand_points(4, 100, 4);
    ad::Tape<float> tf, tc;
    ad::Var<float> yf = ef(tf, tf.constant({4, 100, 4}, x.data()), nn::Mode::kTrain);
    ad::Var<float> yc = ec(tc, tc.constant({4, 100, 4}, x.data()), nn::Mode::kTrain);
    for (int64_t i = 0; i < yf.numel(); ++i) CHECK(yf.data()[i] == doctest::Approx(yc.data()[i]).epsilon(1e-4));
    std::vector<float> seed(yf.numel());
    Rng rs(9);
    for (float& s : seed) s = static_cast<float>(rs.uniform(-1, 1));
    tf.backward(yf, seed.data());
    tc.backward(yc, seed.data());
    auto pf = ef.parameters(), pc = ec.parameters();
    REQUIRE(pf.size() == pc.size());
    // Some gradients cancel to (near) zero: the biases ahead of a training-mode BN, and
    // everything summed over the batch behind the head's BN. Differences are therefore
    // measured against the largest gradient of the model as well as the parameter's own.
    double global = 0;
    for (const ad::Parameter<float>* p : pc)
      for (float g : p->grad) global = std::max(global, double(std::abs(g)));
    REQUIRE(global > 0);
    for (size_t k = 0; k < pf.size(); ++k) {
      CAPTURE(pf[k]->name);
      double scale = 0, worst = 0;
      for (size_t i = 0; i < pf[k]->grad.size(); ++i) {
        scale = std::max(scale, double(std::abs(pc[k]->grad[i])));
        worst = std::max(worst, double(std::abs(pf[k]->grad[i] - pc[k]->grad[i])));
      }
      CHECK_MESSAGE(worst <= 1e-4 * scale + 1e-5 * global,
                    "max diff " << worst << ", scale " << scale << ", global " << global);
    }
  }
}

TEST_CASE("the encoder learns: regressing box half-extents from their point clouds") {
  // 64 random boxes with half-extents in [0.2, 1]^3, 64 points each, uniform inside the box,
  // flag channel random. Adam (lr 3e-3) on the MSE over 4 mini-batches of 16, 30 epochs.
  const int64_t boxes = 64, pts = 64, batch = 16;
  Rng rng(11);
  std::vector<float> x(boxes * pts * 4), target(boxes * 3);
  for (int64_t i = 0; i < boxes; ++i) {
    float e[3];
    for (int k = 0; k < 3; ++k) e[k] = target[i * 3 + k] = static_cast<float>(rng.uniform(0.2, 1.0));
    for (int64_t p = 0; p < pts; ++p) {
      float* q = &x[(i * pts + p) * 4];
      for (int k = 0; k < 3; ++k) q[k] = static_cast<float>(rng.uniform(-e[k], e[k]));
      q[3] = rng.uniform() < 0.5 ? 0.0f : 1.0f;
    }
  }
  Rng init(12);
  nn::PointNetEncoder<float> enc(small_config(), init);
  ad::Adam<float> opt({{enc.parameters(), 3e-3}});
  ad::Tape<float> t;
  auto epoch_loss = [&](bool train) {
    double total = 0;
    for (int64_t b0 = 0; b0 < boxes; b0 += batch) {
      t.clear();
      ad::Var<float> in = t.constant({batch, pts, 4}, &x[b0 * pts * 4]);
      ad::Var<float> tg = t.constant({batch, 3}, &target[b0 * 3]);
      ad::Var<float> loss = nn::mse_loss(enc(t, in, nn::Mode::kTrain), tg);
      total += double(loss.item());
      if (train) {
        opt.zero_grad();
        t.backward(loss);
        opt.step();
      }
    }
    return total / double(boxes / batch);
  };
  const double start = epoch_loss(false);
  for (int e = 0; e < 30; ++e) epoch_loss(true);
  const double end = epoch_loss(false);
  MESSAGE("box half-extent MSE: start " << start << ", after 30 epochs " << end);
  CHECK(end < 0.05 * start);
}

TEST_CASE("permuting the points of each item leaves the output unchanged") {
  Rng init(13);
  nn::PointNetEncoder<float> enc({}, init);
  const int64_t b = 4, n = 300;
  std::vector<float> x = rand_points(b, n, 14);
  // A few training-mode passes give non-trivial running statistics for eval mode.
  for (int k = 0; k < 3; ++k) {
    ad::Tape<float> t;
    std::vector<float> xk = rand_points(b, n, 20 + k);
    enc(t, t.constant({b, n, 4}, xk.data()), nn::Mode::kTrain);
  }
  std::vector<float> xp(x.size());
  Rng pr(15);
  for (int64_t i = 0; i < b; ++i) {
    std::vector<int64_t> perm(n);
    std::iota(perm.begin(), perm.end(), 0);
    for (int64_t k = n - 1; k > 0; --k) std::swap(perm[k], perm[pr.below(k + 1)]);
    for (int64_t p = 0; p < n; ++p) std::copy_n(&x[(i * n + perm[p]) * 4], 4, &xp[(i * n + p) * 4]);
  }
  for (const nn::Mode mode : {nn::Mode::kEval, nn::Mode::kTrain}) {
    CAPTURE(int(mode));
    ad::Tape<float> t;
    ad::Var<float> y = enc(t, t.constant({b, n, 4}, x.data()), mode);
    ad::Var<float> yp = enc(t, t.constant({b, n, 4}, xp.data()), mode);
    // Eval: every point is mapped on its own, so the pooled maxima are the same numbers.
    // Train: the batch statistics are sums in another order (rounding only).
    const double tol = mode == nn::Mode::kEval ? 1e-6 : 1e-4;
    for (int64_t i = 0; i < y.numel(); ++i) CHECK(yp.data()[i] == doctest::Approx(y.data()[i]).epsilon(tol).scale(1.0));
  }
}
