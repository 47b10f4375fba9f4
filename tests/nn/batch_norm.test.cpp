// BatchNorm against values worked out by hand (and confirmed once with torch.nn.BatchNorm1d):
// x = [[1, 0], [2, 0], [3, 0], [6, 4]] (4 rows, 2 channels), gamma = [2, 0.5], beta = [1, -1].
//   channel 0: mean 3, squared deviations 4 + 1 + 0 + 9 = 14, biased var 3.5, unbiased 14/3
//   channel 1: mean 1, squared deviations 1 + 1 + 1 + 9 = 12, biased var 3,   unbiased 4
// After one training step (momentum 0.1): running_mean = [0.3, 0.1],
// running_var = 0.9 + 0.1 [14/3, 4] = [1.36667, 1.3] (PyTorch stores the unbiased variance).
#include <doctest/doctest.h>

#include <cmath>

#include "ukmd/autodiff/ops/elementwise.h"
#include "ukmd/nn/layers.h"
#include "ukmd/nn/ops.h"

using namespace ukmd;

namespace {
const double kX[8] = {1, 0, 2, 0, 3, 0, 6, 4};
constexpr double kEps = 1e-5;
}  // namespace

TEST_CASE_TEMPLATE("batch_norm training mode matches the hand computation", T, float, double) {
  const double tol = std::is_same_v<T, float> ? 1e-5 : 1e-12;
  // The same data as [4, 2] and as [2, 2, 2] (b = 2, n = 2): both normalise over 4 rows.
  for (const ad::Shape& shape : {ad::Shape({4, 2}), ad::Shape({2, 2, 2})}) {
    CAPTURE(shape.str());
    nn::BatchNorm1d<T> bn("bn", 2);
    bn.weight.value = {T(2), T(0.5)};
    bn.bias.value = {T(1), T(-1)};
    ad::Tape<T> t;
    T x[8];
    for (int i = 0; i < 8; ++i) x[i] = static_cast<T>(kX[i]);
    ad::Var<T> y = bn(t, t.constant(shape, x), nn::Mode::kTrain);
    REQUIRE(y.shape() == shape);
    const double mean[2] = {3, 1}, var[2] = {3.5, 3};
    const double gamma[2] = {2, 0.5}, beta[2] = {1, -1};
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 2; ++c) {
        const double want = gamma[c] * (kX[r * 2 + c] - mean[c]) / std::sqrt(var[c] + kEps) + beta[c];
        CHECK(double(y.data()[r * 2 + c]) == doctest::Approx(want).epsilon(tol));
      }
    CHECK(double(y.data()[0]) == doctest::Approx(-1.1380868).epsilon(1e-6));  // torch
    CHECK(double(y.data()[6]) == doctest::Approx(4.2071304).epsilon(1e-6));
    CHECK(double(bn.running.mean[0]) == doctest::Approx(0.3).epsilon(tol));
    CHECK(double(bn.running.mean[1]) == doctest::Approx(0.1).epsilon(tol));
    CHECK(double(bn.running.var[0]) == doctest::Approx(0.9 + 0.1 * 14.0 / 3.0).epsilon(tol));
    CHECK(double(bn.running.var[1]) == doctest::Approx(0.9 + 0.1 * 4.0).epsilon(tol));
    CHECK(bn.running.batches_tracked == 1);
  }
}

TEST_CASE_TEMPLATE("batch_norm eval mode uses the running statistics", T, float, double) {
  nn::BatchNorm1d<T> bn("bn", 2);
  bn.weight.value = {T(2), T(0.5)};
  bn.bias.value = {T(1), T(-1)};
  bn.running.mean = {T(0.3), T(0.1)};
  bn.running.var = {T(0.9 + 0.1 * 14.0 / 3.0), T(1.3)};
  ad::Tape<T> t;
  T x[8];
  for (int i = 0; i < 8; ++i) x[i] = static_cast<T>(kX[i]);
  ad::Var<T> y = bn(t, t.constant({4, 2}, x), nn::Mode::kEval);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 2; ++c) {
      const double rm = double(bn.running.mean[c]), rv = double(bn.running.var[c]);
      const double g = c == 0 ? 2 : 0.5, b = c == 0 ? 1 : -1;
      CHECK(double(y.data()[r * 2 + c]) ==
            doctest::Approx(g * (kX[r * 2 + c] - rm) / std::sqrt(rv + kEps) + b).epsilon(1e-5));
    }
  CHECK(double(y.data()[0]) == doctest::Approx(2.1975541).epsilon(1e-6));  // torch, eval
  CHECK(double(y.data()[7]) == doctest::Approx(0.7102567).epsilon(1e-6));
  CHECK(bn.running.batches_tracked == 0);  // eval leaves the statistics alone
}

TEST_CASE("batch_norm training gradient by hand: a constant channel shift has zero gradient") {
  // With gamma = 1 the gradient of sum_r w_r y_r with respect to x is
  // istd (w - mean(w) - xh mean(w xh)); for w = 1 it vanishes (the output is shift-free).
  ad::Tape<double> t;
  ad::Var<double> x = t.leaf({4, 2}, kX);
  ad::Var<double> g = t.constant({2}, 1.0), b = t.constant({2}, 0.0);
  ad::Var<double> y = nn::batch_norm(x, g, b, nn::Mode::kTrain, nullptr);
  const double seed[8] = {1, 1, 1, 1, 1, 1, 1, 1};
  t.backward(y, seed);
  for (int i = 0; i < 8; ++i) CHECK(std::abs(x.grad()[i]) < 1e-12);
}

TEST_CASE("batch_norm statistics are stable for large offsets") {
  // Values 1e4 + {0, 1, 2, 3}: naive E[x^2] - E[x]^2 in float loses every digit.
  ad::Tape<float> t;
  float x[600];
  for (int i = 0; i < 600; ++i) x[i] = 10000.0f + float(i % 4);
  nn::BatchNormStats<float> rs(1);
  nn::batch_norm(t.constant({600, 1}, x), t.constant({1}, 1.0f), t.constant({1}, 0.0f), nn::Mode::kTrain, &rs,
                 {1e-5, 1.0});
  CHECK(double(rs.mean[0]) == doctest::Approx(10001.5).epsilon(1e-7));
  CHECK(double(rs.var[0]) == doctest::Approx(1.25 * 600.0 / 599.0).epsilon(1e-4));
}
