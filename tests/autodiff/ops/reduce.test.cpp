#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "grad_registry.h"
#include "ukmd/autodiff/ops.h"

using namespace ukmd;
using ad::Shape;
using ad::Tape;
using ad::Var;
using Args = std::span<const Var<double>>;

namespace {
using test::rand_input;

UKMD_GRAD_CASE("sum", [](Tape<double>&, Args x) { return ad::sum(x[0]); }, {rand_input({2, 3, 4}, 101)});
UKMD_GRAD_CASE("mean", [](Tape<double>&, Args x) { return ad::mean(x[0]); }, {rand_input({2, 3, 4}, 102)});
UKMD_GRAD_CASE("sum_axis middle", [](Tape<double>&, Args x) { return ad::sum(x[0], 1); }, {rand_input({2, 3, 4}, 103)});
UKMD_GRAD_CASE("sum_axis last keepdim", [](Tape<double>&, Args x) { return ad::sum(x[0], -1, true); },
               {rand_input({2, 3, 4}, 104)});
UKMD_GRAD_CASE("mean_axis first", [](Tape<double>&, Args x) { return ad::mean(x[0], 0); }, {rand_input({3, 5}, 105)});
// keepdim result broadcast back against the input, the input used twice: x - mean(x, 1).
UKMD_GRAD_CASE("mean_axis keepdim centring (input used twice, broadcast)",
               [](Tape<double>&, Args x) { return ad::square(x[0] - ad::mean(x[0], 1, true)); },
               {rand_input({4, 6, 3}, 106)});
UKMD_GRAD_CASE("max", [](Tape<double>&, Args x) { return ad::max(x[0], 1).values; }, {rand_input({3, 7, 2}, 107)});
UKMD_GRAD_CASE("min", [](Tape<double>&, Args x) { return ad::min(x[0], -1, true).values; }, {rand_input({4, 5}, 108)});
UKMD_GRAD_CASE("max of the whole tensor", [](Tape<double>&, Args x) { return ad::max(x[0]); },
               {rand_input({3, 4, 2}, 110)});
UKMD_GRAD_CASE("min of the whole tensor", [](Tape<double>&, Args x) { return ad::min(x[0]) * x[0]; },
               {rand_input({2, 5}, 111)});
UKMD_GRAD_CASE("max pooled then broadcast (input used twice)",
               [](Tape<double>&, Args x) { return x[0] * ad::max(x[0], 0, true).values; }, {rand_input({5, 3}, 109)});
}  // namespace

TEST_CASE("reductions match loops, shapes follow axis and keepdim") {
  Tape<double> t;
  std::vector<double> v(24);
  for (int i = 0; i < 24; ++i) v[i] = std::sin(1.3 * i);
  Var<double> x = t.constant({2, 3, 4}, v.data());
  CHECK(ad::sum(x).shape() == Shape{});
  double total = 0;
  for (double e : v) total += e;
  CHECK(ad::sum(x).item() == doctest::Approx(total));
  CHECK(ad::mean(x).item() == doctest::Approx(total / 24));

  Var<double> s1 = ad::sum(x, 1);
  CHECK(s1.shape() == Shape{2, 4});
  CHECK(ad::sum(x, 1, true).shape() == Shape{2, 1, 4});
  CHECK(ad::mean(x, -1).shape() == Shape{2, 3});
  for (int o = 0; o < 2; ++o)
    for (int i = 0; i < 4; ++i) {
      double s = 0;
      for (int k = 0; k < 3; ++k) s += v[(o * 3 + k) * 4 + i];
      CHECK(s1.data()[o * 4 + i] == doctest::Approx(s));
    }

  ad::ArgReduce<double> mx = ad::max(x, 2);
  ad::ArgReduce<double> mn = ad::min(x, 2);
  CHECK(mx.values.shape() == Shape{2, 3});
  for (int r = 0; r < 6; ++r) {
    int amax = 0, amin = 0;
    for (int k = 1; k < 4; ++k) {
      if (v[r * 4 + k] > v[r * 4 + amax]) amax = k;
      if (v[r * 4 + k] < v[r * 4 + amin]) amin = k;
    }
    CHECK(mx.index[r] == amax);
    CHECK(mn.index[r] == amin);
    CHECK(mx.values.data()[r] == v[r * 4 + amax]);
    CHECK(mn.values.data()[r] == v[r * 4 + amin]);
  }
}

TEST_CASE("max routes the gradient to the first of tied maxima") {
  Tape<double> t;
  const double v[5] = {1, 3, 3, -2, 3};
  Var<double> x = t.leaf({5}, v);
  ad::ArgReduce<double> m = ad::max(x, 0);
  CHECK(m.index[0] == 1);
  t.backward(m.values);
  const double expect[5] = {0, 1, 0, 0, 0};
  for (int i = 0; i < 5; ++i) CHECK(x.grad()[i] == expect[i]);
}

TEST_CASE("a large float sum is accurate and independent of blocking") {
  Tape<float> t;
  const int64_t n = 200003;  // several blocks plus a tail
  std::vector<float> v(n, 0.1f);
  Var<float> x = t.constant({n}, v.data());
  CHECK(ad::sum(x).item() == doctest::Approx(double(n) * double(0.1f)).epsilon(1e-6));
  CHECK(ad::mean(x).item() == doctest::Approx(0.1f).epsilon(1e-6));
}

TEST_CASE("reduction errors name the op and the shape") {
  Tape<float> t;
  Var<float> x = t.constant({2, 3}, 1.0f);
  auto expect_error = [](auto&& f, const char* op, const char* shape) {
    try {
      f();
      FAIL("expected an error");
    } catch (const std::invalid_argument& e) {
      const std::string msg = e.what();
      CHECK(msg.find(op) != std::string::npos);
      CHECK(msg.find(shape) != std::string::npos);
    }
  };
  expect_error([&] { (void)ad::sum(x, 2); }, "sum_axis", "[2,3]");
  expect_error([&] { (void)ad::max(x, -3); }, "max", "[2,3]");
  Var<float> e = t.constant({2, 0}, 1.0f);
  expect_error([&] { (void)ad::min(e, 1); }, "min", "[2,0]");
  expect_error([&] { (void)ad::mean(e); }, "mean", "[2,0]");
}

TEST_CASE("max and min of a whole tensor: a scalar holding the extreme element") {
  Tape<double> t;
  const double v[] = {0.5, -2.0, 3.0, 3.0, 1.0, -0.25};
  Var<double> x = t.leaf(Shape{2, 3}, v);
  Var<double> mx = ad::max(x), mn = ad::min(x);
  CHECK(mx.shape() == Shape{});
  CHECK(mx.item() == 3.0);
  CHECK(mn.item() == -2.0);
  t.backward(mx);
  CHECK(x.grad()[2] == 1.0);  // the first of the tied maxima takes the gradient
  CHECK(x.grad()[3] == 0.0);
}
