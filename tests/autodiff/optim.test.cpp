#include <doctest/doctest.h>

#include <cmath>

#include "ukmd/autodiff/ops.h"
#include "ukmd/autodiff/optim.h"

using namespace ukmd;

namespace {
// loss = sum_i w_i (x_i - t_i)^2 with w = 1..4, built on the tape each step.
template <class T, class Opt>
void run_steps(ad::Parameter<T>& x, Opt& opt, int steps) {
  const T target[4] = {T(0.2), T(0.1), T(-0.3), T(1.0)};
  const T w[4] = {1, 2, 3, 4};
  ad::Tape<T> tape;
  for (int s = 0; s < steps; ++s) {
    tape.clear();
    opt.zero_grad();
    ad::Var<T> d = tape.param(x) - tape.constant({4}, target);
    ad::Var<T> l = ad::mul(ad::square(d), tape.constant({4}, w));
    const T ones[4] = {1, 1, 1, 1};
    tape.backward(l, ones);
    opt.step();
  }
}
}  // namespace

TEST_CASE("Adam follows PyTorch's trajectory (figures recorded from torch.optim.Adam, lr 0.1)") {
  // Recorded with torch 1.13 in float64: x after steps 1, 5 and 10.
  const double after1[4] = {0.900000000625, -1.90000000011905, 0.400000000208333, 2.9000000000625};
  const double after5[4] = {0.511504284700446, -1.50277455404233, 0.0115042824699862, 2.50295578032153};
  const double after10[4] = {0.117298130541268, -1.02293452631324, -0.382701873168842, 2.02458683583974};
  auto check = [](const ad::Parameter<double>& p, const double* ref) {
    for (int i = 0; i < 4; ++i) CHECK(p.value[i] == doctest::Approx(ref[i]).epsilon(1e-12));
  };
  ad::Parameter<double> x("x", {4});
  x.value = {1.0, -2.0, 0.5, 3.0};
  ad::Adam<double> opt({{{&x}, 0.1}});
  run_steps(x, opt, 1);
  check(x, after1);
  run_steps(x, opt, 4);
  check(x, after5);
  run_steps(x, opt, 5);
  check(x, after10);
  CHECK(opt.steps() == 10);

  // The float path agrees to float rounding.
  ad::Parameter<float> xf("x", {4});
  xf.value = {1.0f, -2.0f, 0.5f, 3.0f};
  ad::Adam<float> optf({{{&xf}, 0.1}});
  run_steps(xf, optf, 10);
  for (int i = 0; i < 4; ++i) CHECK(xf.value[i] == doctest::Approx(after10[i]).epsilon(1e-5));
}

TEST_CASE("Adam's first step moves every coordinate by lr, whatever the gradient's scale") {
  // Closed form: after one step m/(sqrt(v)) = sign(g) exactly (bias-corrected), so |dx| = lr.
  ad::Parameter<double> x("x", {3});
  x.value = {1.0, 2.0, 3.0};
  x.grad = {1e-3, -5.0, 1e4};
  ad::Adam<double> opt({{{&x}, 0.05}});
  opt.step();
  CHECK(x.value[0] == doctest::Approx(1.0 - 0.05).epsilon(1e-6));
  CHECK(x.value[1] == doctest::Approx(2.0 + 0.05).epsilon(1e-9));
  CHECK(x.value[2] == doctest::Approx(3.0 - 0.05).epsilon(1e-9));
}

TEST_CASE("parameter groups keep their own learning rates, large vectors split over threads") {
  const int64_t n = 300000;  // above the parallel threshold
  ad::Parameter<float> a("a", {n}, 1.0f), b("b", {3}, 1.0f);
  for (int64_t i = 0; i < n; ++i) a.grad[i] = (i % 2) ? 1.0f : -1.0f;
  b.grad = {1.0f, 1.0f, 1.0f};
  ad::Adam<float> opt({{{&a}, 0.1}, {{&b}, 0.01}});
  opt.step();
  for (int64_t i = 0; i < n; i += 9973) CHECK(a.value[i] == doctest::Approx((i % 2) ? 0.9f : 1.1f).epsilon(1e-6));
  CHECK(b.value[0] == doctest::Approx(0.99f).epsilon(1e-6));
}

TEST_CASE("SGD with momentum follows PyTorch (recorded, lr 0.1, momentum 0.9, loss sum x^2)") {
  ad::Parameter<double> y("y", {2});
  y.value = {1.0, -2.0};
  ad::SGD<double> opt({{{&y}, 0.1}}, 0.9);
  ad::Tape<double> t;
  for (int s = 0; s < 3; ++s) {
    t.clear();
    opt.zero_grad();
    ad::Var<double> l = ad::square(t.param(y));
    const double ones[2] = {1, 1};
    t.backward(l, ones);
    opt.step();
  }
  CHECK(y.value[0] == doctest::Approx(0.0619999999999999).epsilon(1e-12));
  CHECK(y.value[1] == doctest::Approx(-0.124).epsilon(1e-12));
}

TEST_CASE("Adam and SGD of one group: ({&p, &q}, lr) steps exactly as the grouped form") {
  ad::Parameter<float> p1("p", {2}, 1.0f), q1("q", {1}, -1.0f), p2("p", {2}, 1.0f), q2("q", {1}, -1.0f);
  ad::Adam<float> flat({&p1, &q1}, 0.05);
  ad::Adam<float> grouped({{{&p2, &q2}, 0.05}});
  ad::SGD<float> sflat({&p1}, 0.1, 0.5);
  ad::SGD<float> sgrouped({{{&p2}, 0.1}}, 0.5);
  for (int s = 0; s < 5; ++s) {
    for (ad::Parameter<float>* p : {&p1, &q1, &p2, &q2})
      for (size_t i = 0; i < p->grad.size(); ++i) p->grad[i] = p->value[i] * 2.0f + float(s);
    flat.step();
    grouped.step();
    sflat.step();
    sgrouped.step();
  }
  CHECK(p1.value == p2.value);
  CHECK(q1.value == q2.value);
  CHECK(p1.value[0] != 1.0f);
}
