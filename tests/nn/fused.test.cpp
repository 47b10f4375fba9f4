// The fused layers equal their compositions (ad::linear -> batch_norm -> ad::leaky_relu
// [-> ad::max over the points]) in float: values, every gradient, and the running-statistics
// update.
#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "ukmd/autodiff/ops/elementwise.h"
#include "ukmd/autodiff/ops/linalg.h"
#include "ukmd/autodiff/ops/reduce.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/rng.h"
#include "ukmd/nn/ops.h"

using namespace ukmd;

namespace {

struct Result {
  std::vector<float> y, gx, gw, gb, gg, gbeta, rmean, rvar;
};

std::vector<float> randv(int64_t n, uint64_t seed, double lo = -1, double hi = 1) {
  Rng r(seed);
  std::vector<float> v(n);
  for (float& f : v) f = static_cast<float>(r.uniform(lo, hi));
  return v;
}

Result run(bool fused, bool pool, nn::Mode mode, const ad::Shape& xs, int64_t out) {
  const int64_t in = xs[-1];
  std::vector<float> x = randv(xs.numel(), 1, -2, 3);  // offset inputs: non-zero means
  ad::Parameter<float> W("W", {out, in}), b("b", {out}), g("g", {out}), beta("beta", {out});
  auto set = [](ad::Parameter<float>& p, const std::vector<float>& v) { p.value.assign(v.begin(), v.end()); };
  set(W, randv(out * in, 2));
  set(b, randv(out, 3));
  set(g, randv(out, 4, -1.5, 1.5));  // negative gammas too: the max flips to the argmin
  set(beta, randv(out, 5));
  nn::BatchNormStats<float> rs(out);
  rs.mean = randv(out, 6);
  rs.var = randv(out, 7, 0.5, 2);
  ad::Tape<float> t;
  ad::Var<float> X = t.leaf(xs, x.data());
  ad::Var<float> Wv = t.param(W), bv = t.param(b), gv = t.param(g), betav = t.param(beta);
  ad::Var<float> y;
  if (fused) {
    y = pool ? nn::dense_bn_lrelu_max(X, Wv, bv, gv, betav, mode, &rs, 0.2)
             : nn::dense_bn_lrelu(X, Wv, bv, gv, betav, mode, &rs, 0.2);
  } else {
    y = ad::leaky_relu(nn::batch_norm(ad::linear(X, Wv, bv), gv, betav, mode, &rs), 0.2);
    if (pool) y = ad::max(y, 1).values;
  }
  std::vector<float> seed = randv(y.numel(), 8);
  t.backward(y, seed.data());
  Result r;
  r.y.assign(y.data(), y.data() + y.numel());
  r.gx.assign(X.grad(), X.grad() + X.numel());
  r.gw.assign(W.grad.begin(), W.grad.end()), r.gb.assign(b.grad.begin(), b.grad.end());
  r.gg.assign(g.grad.begin(), g.grad.end()), r.gbeta.assign(beta.grad.begin(), beta.grad.end());
  r.rmean = rs.mean, r.rvar = rs.var;
  return r;
}

void check_close(const std::vector<float>& a, const std::vector<float>& b, double tol, const std::string& what) {
  REQUIRE(a.size() == b.size());
  double scale = 1e-3;
  for (float v : b) scale = std::max(scale, double(std::abs(v)));
  double worst = 0;
  for (size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(double(a[i]) - double(b[i])));
  CHECK_MESSAGE(worst <= tol * scale, what << ": max abs difference " << worst << " (scale " << scale << ")");
}

}  // namespace

TEST_CASE("fused dense_bn_lrelu equals the composition") {
  for (const bool pool : {false, true})
    for (const nn::Mode mode : {nn::Mode::kTrain, nn::Mode::kEval})
      for (const ad::Shape& xs : {ad::Shape({4, 300, 8}), ad::Shape({3, 5, 8})}) {
        CAPTURE(pool);
        CAPTURE(int(mode));
        CAPTURE(xs.str());
        const Result a = run(true, pool, mode, xs, 16);
        const Result b = run(false, pool, mode, xs, 16);
        check_close(a.y, b.y, 1e-5, "y");
        check_close(a.gx, b.gx, 1e-4, "dx");
        check_close(a.gw, b.gw, 1e-4, "dW");
        check_close(a.gg, b.gg, 1e-4, "dgamma");
        check_close(a.gbeta, b.gbeta, 1e-5, "dbeta");
        // In training mode the bias gradient is zero up to rounding (~1e-6) in both.
        check_close(a.gb, b.gb, mode == nn::Mode::kTrain ? 1e-2 : 1e-5, "db");
        check_close(a.rmean, b.rmean, 1e-6, "running mean");
        check_close(a.rvar, b.rvar, 1e-6, "running var");
      }
  // The head-layer shape [b, c] (no points axis).
  const Result a = run(true, false, nn::Mode::kTrain, ad::Shape({16, 32}), 8);
  const Result b = run(false, false, nn::Mode::kTrain, ad::Shape({16, 32}), 8);
  check_close(a.y, b.y, 1e-5, "y [b,c]");
  check_close(a.gx, b.gx, 1e-4, "dx [b,c]");
  check_close(a.gw, b.gw, 1e-4, "dW [b,c]");
}

TEST_CASE("fused layer results do not depend on the thread count") {
  const int before = num_threads();
  set_num_threads(1);
  const Result one = run(true, true, nn::Mode::kTrain, ad::Shape({4, 600, 8}), 16);
  set_num_threads(2);
  const Result two = run(true, true, nn::Mode::kTrain, ad::Shape({4, 600, 8}), 16);
  set_num_threads(before);
  CHECK(one.y == two.y);
  CHECK(one.gx == two.gx);
  CHECK(one.gw == two.gw);
  CHECK(one.gg == two.gg);
}
