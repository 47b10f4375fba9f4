#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "ukmd/autodiff/ops.h"

using namespace ukmd;
using ad::Tape;
using ad::Var;

TEST_CASE("gradients accumulate in parameters across backward passes until zero_grad") {
  ad::Parameter<double> x("x", {3});
  x.value = {1, 2, 3};
  Tape<double> t;
  for (int pass = 0; pass < 2; ++pass) {
    t.clear();
    Var<double> X = t.param(x);
    Var<double> y = X * X * 2.0 + 1.0;  // dy/dx = 4x
    const double ones[3] = {1, 1, 1};
    t.backward(y, ones);
  }
  CHECK(x.grad[0] == doctest::Approx(8.0));
  CHECK(x.grad[2] == doctest::Approx(24.0));
  x.zero_grad();
  CHECK(x.grad[1] == 0.0);
}

TEST_CASE("constants and what depends only on them carry no gradient") {
  Tape<float> t;
  Var<float> c = t.constant({4}, 2.0f);
  Var<float> d = ad::exp(c) * 3.0f;
  CHECK_FALSE(c.needs_grad());
  CHECK_FALSE(d.needs_grad());
  const float v[4] = {1, 2, 3, 4};
  Var<float> x = t.leaf({4}, v);
  Var<float> y = x * d;
  CHECK(y.needs_grad());
  const float ones[4] = {1, 1, 1, 1};
  t.backward(y, ones);
  CHECK(x.grad()[0] == doctest::Approx(3.0f * std::exp(2.0f)));
}

TEST_CASE("a cleared tape rebuilds the same graph without growing its arena") {
  ad::Parameter<float> x("x", {1000}, 0.5f);
  Tape<float> t;
  int64_t capacity = 0;
  for (int step = 0; step < 5; ++step) {
    t.clear();
    Var<float> y = ad::sin(t.param(x)) * ad::cos(t.param(x)) + 1.0f;
    for (int k = 0; k < 50; ++k) y = ad::tanh(y);
    if (step == 1) capacity = t.arena_capacity();
    if (step > 1) CHECK(t.arena_capacity() == capacity);
    CHECK(t.size() == 56);  // 2 params, sin, cos, mul, add_scalar, 50 tanh
  }
}

TEST_CASE("backward of a non-scalar without a seed is an error naming the shape") {
  Tape<float> t;
  const float v[2] = {1, 2};
  Var<float> x = t.leaf({2}, v);
  try {
    t.backward(ad::exp(x));
    FAIL("expected an error");
  } catch (const std::invalid_argument& e) {
    CHECK(std::string(e.what()).find("[2]") != std::string::npos);
  }
}

TEST_CASE("anomaly mode names the first op that produced NaN or Inf") {
  Tape<float> t;
  t.set_anomaly_detection(true);
  const float v[3] = {1.0f, -1.0f, 2.0f};
  Var<float> x = t.leaf({3}, v);
  Var<float> y = ad::exp(x);
  try {
    (void)ad::log(ad::neg(y) + 1.0f);  // log of a negative: NaN
    FAIL("expected an anomaly");
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    CHECK(msg.find("'log'") != std::string::npos);
    CHECK(msg.find("NaN") != std::string::npos);
  }
  // In backward: sqrt at 0 has an infinite derivative.
  t.clear();
  const float z[1] = {0.0f};
  Var<float> s = ad::sqrt(t.leaf({1}, z));
  CHECK_THROWS_WITH_AS(t.backward(s), doctest::Contains("'sqrt'"), std::runtime_error);
}

TEST_CASE("inputs from different tapes are refused") {
  Tape<float> a, b;
  Var<float> x = a.constant({1}, 1.0f), y = b.constant({1}, 1.0f);
  CHECK_THROWS_AS((void)(x + y), std::invalid_argument);
}

TEST_CASE("tape misuse is an error: a Var after clear(), a second backward without clear()") {
  ad::Parameter<double> p("p", {1}, 2.0);
  ad::Tape<double> t;
  ad::Var<double> y = ad::square(t.param(p));  // dy/dp = 2 p = 4
  t.backward(y);
  CHECK(p.grad[0] == 4.0);
  // a second pass would add a second gradient (8): refused, naming the way out
  CHECK_THROWS_WITH_AS(t.backward(y), doctest::Contains("clear()"), std::logic_error);
  CHECK(p.grad[0] == 4.0);
  t.clear();
  // the old graph's Vars are dead, whatever the new graph holds
  ad::Var<double> z = ad::square(t.param(p));
  CHECK_THROWS_WITH_AS(y.item(), doctest::Contains("Tape::clear()"), std::logic_error);
  CHECK_THROWS_AS(t.backward(y), std::logic_error);
  CHECK_THROWS_AS(y + z, std::logic_error);
  CHECK(z.item() == 4.0);
  // gradients add up across graphs: build again after clear()
  t.backward(z);
  CHECK(p.grad[0] == 8.0);
}

TEST_CASE("tape: kept constants survive clear(), the graph after them does not") {
  // a least-squares fit of p to a fixed cloud y, the cloud recorded once and kept
  const std::vector<double> y = {1, 2, 3, 4, 5, 6};
  ad::Parameter<double> p("p", {2, 3}, 0.0);
  Tape<double> t;
  Var<double> Y = t.constant({2, 3}, y.data());
  Var<double> twice = Y * 2.0;  // computed from constants alone: may be kept too
  t.keep();
  CHECK(t.kept() == 2);
  int64_t capacity = 0;
  Var<double> stale;
  for (int step = 0; step < 4; ++step) {
    t.clear();
    p.zero_grad();
    Var<double> f = ad::sum(ad::square(t.param(p) - Y));
    if (step == 0) stale = f;
    t.backward(f);
    for (int i = 0; i < 6; ++i) CHECK(p.grad[i] == doctest::Approx(2 * (p.value[i] - y[i])));
    for (int i = 0; i < 6; ++i) p.value[i] -= 0.25 * p.grad[i];
    if (step == 1) capacity = t.arena_capacity();
    if (step > 1) CHECK(t.arena_capacity() == capacity);
    CHECK(t.size() == 2 + 4);  // kept, then param, sub, square, sum
  }
  for (int i = 0; i < 6; ++i) CHECK(p.value[i] == doctest::Approx(y[i]).epsilon(0.1));
  // kept Vars are live and unchanged; a Var of a dropped graph is dead even where its id is
  // taken again by a node of the new graph
  CHECK(Y.data()[5] == 6.0);
  CHECK(twice.data()[0] == 2.0);
  CHECK_THROWS_AS(stale.item(), std::logic_error);
  // a node with a gradient cannot be kept: its value would go stale when p moves
  Var<double> P = t.param(p);
  CHECK_THROWS_WITH_AS(t.keep(), doctest::Contains("carries a gradient"), std::logic_error);
  (void)P;
  // reset() drops the kept nodes as well
  t.reset();
  CHECK(t.size() == 0);
  CHECK_THROWS_AS(Y.item(), std::logic_error);
  Var<double> fresh = t.constant({1}, 7.0);
  CHECK(fresh.item() == 7.0);
  CHECK_THROWS_AS(twice.data(), std::logic_error);
}

TEST_CASE("tape: scalars of any arithmetic type on a float tape, Var and Shape print") {
  ukmd::ad::Tape<float> t;
  const float xs[] = {1.0f, 2.0f, 3.0f};
  auto x = t.leaf(ukmd::ad::Shape{3}, xs);
  // x * 2.0 (double), x + 1 (int), 0.5 / x and 3 - x: the same values as with float literals
  auto y = x * 2.0 + 1 - 0.5 / x;
  auto z = x * 2.0f + 1.0f - 0.5f / x;
  for (int i = 0; i < 3; ++i) CHECK(y.data()[i] == z.data()[i]);
  CHECK((3 - x).data()[0] == 2.0f);
  CHECK((x / 4).data()[1] == 0.5f);
  std::ostringstream s;
  s << x.shape() << " " << x;
  CHECK(s.str() == "[3] Var[3] {1, 2, 3}");
  const std::vector<float> many(10, 0.0f);
  std::ostringstream m;
  m << t.leaf(ukmd::ad::Shape{2, 5}, many.data());
  CHECK(m.str() == "Var[2,5] {0, 0, 0, 0, 0, 0, 0, 0, ...}");
  t.clear();
  std::ostringstream dead;
  CHECK_THROWS_AS(dead << x, std::logic_error);
}

TEST_CASE("tape: NoGrad records no gradient for a scope, then restores recording") {
  ukmd::ad::Parameter<float> p("p", {3}, 2.0f);
  ukmd::ad::Tape<float> t;
  {
    ukmd::ad::NoGrad<float> off(t);
    CHECK(!t.grad_enabled());
    auto y = ukmd::ad::sum(ukmd::ad::square(t.param(p)) * 3.0);
    CHECK(y.item() == 36.0f);
    CHECK(!y.needs_grad());
    const float one = 1.0f;
    CHECK(!t.leaf(ukmd::ad::Shape{1}, &one).needs_grad());
    t.backward(y);  // nothing upstream records a gradient
  }
  CHECK(t.grad_enabled());
  for (float g : p.grad) CHECK(g == 0.0f);
  t.clear();
  auto z = ukmd::ad::sum(ukmd::ad::square(t.param(p)));
  CHECK(z.needs_grad());
  t.backward(z);
  CHECK(p.grad[0] == 4.0f);
}
