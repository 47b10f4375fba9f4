#include <doctest/doctest.h>

#include <vector>

#include "grad_registry.h"
#include "ukmd/autodiff/ops.h"
#include "ukmd/engine/chamfer.h"

using namespace ukmd;
using ad::Shape;
using ad::Tape;
using ad::Var;
using Args = std::span<const Var<double>>;

namespace {
using test::rand_input;

UKMD_GRAD_CASE("chamfer [n,3] x [m,3]", [](Tape<double>&, Args x) { return ad::chamfer(x[0], x[1]); },
               {rand_input({7, 3}, 501), rand_input({9, 3}, 502)});
UKMD_GRAD_CASE("chamfer batched [b,n,3] x [b,m,3], constant targets",
               [](Tape<double>&, Args x) { return ad::chamfer(x[0], x[1]); },
               {rand_input({2, 5, 3}, 503), rand_input({2, 6, 3}, 504, -1, 1, false)});
UKMD_GRAD_CASE("chamfer of a cloud against its scaled self (input used twice)",
               [](Tape<double>&, Args x) { return ad::chamfer(x[0], x[0] * 1.5); }, {rand_input({8, 3}, 505)});
}  // namespace

TEST_CASE("chamfer op: float tape runs the engine kernel and matches the double reference") {
  const auto xs = rand_input({3, 40, 3}, 506).value, ys = rand_input({3, 33, 3}, 507).value;
  std::vector<float> xf(xs.begin(), xs.end()), yf(ys.begin(), ys.end());
  Tape<float> tf;
  Var<float> X = tf.leaf({3, 40, 3}, xf.data()), Y = tf.leaf({3, 33, 3}, yf.data());
  Var<float> c = ad::chamfer(X, Y);
  tf.backward(ad::sum(c));
  Tape<double> td;
  Var<double> Xd = td.leaf({3, 40, 3}, xs.data()), Yd = td.leaf({3, 33, 3}, ys.data());
  Var<double> cd = ad::chamfer(Xd, Yd);
  td.backward(ad::sum(cd));
  for (int p = 0; p < 3; ++p) CHECK(c.data()[p] == doctest::Approx(cd.data()[p]).epsilon(1e-5));
  for (int i = 0; i < 3 * 40 * 3; ++i) CHECK(X.grad()[i] == doctest::Approx(Xd.grad()[i]).epsilon(1e-4).scale(1e-3));
  for (int i = 0; i < 3 * 33 * 3; ++i) CHECK(Y.grad()[i] == doctest::Approx(Yd.grad()[i]).epsilon(1e-4).scale(1e-3));
  CHECK_THROWS_AS(ad::chamfer(X, tf.leaf({3, 33, 2}, yf.data())), std::exception);
}
