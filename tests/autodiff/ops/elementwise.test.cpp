#include <doctest/doctest.h>

#include <cmath>

#include "grad_registry.h"
#include "ukmd/autodiff/ops.h"

using namespace ukmd;
using ad::Shape;
using ad::Tape;
using ad::Var;
using Args = std::span<const Var<double>>;

namespace {
using test::rand_input;
#define UNARY_CASE(op_name, expr, lo, hi) \
  UKMD_GRAD_CASE(op_name, [](Tape<double>&, Args x) { return expr; }, {rand_input({2, 3, 4}, __LINE__, lo, hi)})

UNARY_CASE("neg", ad::neg(x[0]), -1, 1);
UNARY_CASE("exp", ad::exp(x[0]), -1, 1);
UNARY_CASE("log", ad::log(x[0]), 0.2, 2);
UNARY_CASE("sqrt", ad::sqrt(x[0]), 0.2, 2);
UNARY_CASE("abs", ad::abs(x[0]), -1, 1);
UNARY_CASE("square", ad::square(x[0]), -1, 1);
UNARY_CASE("reciprocal", ad::reciprocal(x[0]), 0.5, 2);
UNARY_CASE("sin", ad::sin(x[0]), -3, 3);
UNARY_CASE("cos", ad::cos(x[0]), -3, 3);
UNARY_CASE("asin", ad::asin(x[0]), -0.9, 0.9);
UNARY_CASE("acos", ad::acos(x[0]), -0.9, 0.9);
UNARY_CASE("atan", ad::atan(x[0]), -3, 3);
UNARY_CASE("tanh", ad::tanh(x[0]), -2, 2);
UNARY_CASE("sigmoid", ad::sigmoid(x[0]), -3, 3);
UNARY_CASE("relu", ad::relu(x[0]), -1, 1);
UNARY_CASE("leaky_relu", ad::leaky_relu(x[0], 0.2), -1, 1);
UNARY_CASE("clamp", ad::clamp(x[0], -0.5, 0.4), -1, 1);
UNARY_CASE("add_scalar", x[0] + 2.5, -1, 1);
UNARY_CASE("mul_scalar", x[0] * -1.5, -1, 1);
UNARY_CASE("pow_scalar", ad::pow_scalar(x[0], 2.5), 0.3, 2);
UNARY_CASE("scalar minus and over", (1.0 - x[0]) * (2.0 / x[0]), 0.5, 2);

#define BINARY_CASE(op_name, expr, sa, sb, lo, hi)                    \
  UKMD_GRAD_CASE(op_name, [](Tape<double>&, Args x) { return expr; }, \
                 {rand_input(sa, __LINE__, lo, hi), rand_input(sb, __LINE__ + 1000, lo, hi)})

BINARY_CASE("add", x[0] + x[1], Shape({2, 3}), Shape({2, 3}), -1, 1);
BINARY_CASE("sub", x[0] - x[1], Shape({2, 3}), Shape({2, 3}), -1, 1);
BINARY_CASE("mul", x[0] * x[1], Shape({2, 3}), Shape({2, 3}), -1, 1);
BINARY_CASE("div", x[0] / x[1], Shape({2, 3}), Shape({2, 3}), 0.5, 2);
BINARY_CASE("atan2", ad::atan2(x[0], x[1]), Shape({4, 3}), Shape({4, 3}), 0.2, 2);
UKMD_GRAD_CASE("atan2 in every quadrant", [](Tape<double>&, Args x) { return ad::atan2(x[0], x[1]); },
               {{Shape({4}), {0.5, 0.5, -0.5, -0.5}, true}, {Shape({4}), {0.7, -0.7, 0.7, -0.7}, true}});
BINARY_CASE("minimum", ad::minimum(x[0], x[1]), Shape({4, 3}), Shape({4, 3}), -1, 1);
BINARY_CASE("maximum", ad::maximum(x[0], x[1]), Shape({4, 3}), Shape({4, 3}), -1, 1);
// Broadcasting over leading dimensions, and a stretched middle dimension.
BINARY_CASE("add broadcast [b,n,3]+[3]", x[0] + x[1], Shape({2, 4, 3}), Shape({3}), -1, 1);
BINARY_CASE("mul broadcast [b,n,3]*[n,3]", x[0] * x[1], Shape({2, 4, 3}), Shape({4, 3}), -1, 1);
BINARY_CASE("div broadcast [b,1,c]/[b,n,c]", x[0] / x[1], Shape({2, 1, 3}), Shape({2, 4, 3}), 0.5, 2);
BINARY_CASE("sub broadcast scalar", x[0] - x[1], Shape({2, 3}), Shape({}), -1, 1);
// One input used twice: both contributions must accumulate.
UKMD_GRAD_CASE("input used twice", [](Tape<double>&, Args x) { return x[0] * x[0] + ad::exp(x[0]); },
               {rand_input({5}, 11)});
// A constant input in the graph is pruned but the other input still gets its gradient.
UKMD_GRAD_CASE("constant operand pruned", [](Tape<double>&, Args x) { return x[0] * x[1]; },
               {rand_input({5}, 12), rand_input({5}, 13, -1, 1, false)});
}  // namespace

TEST_CASE("elementwise values match the scalar functions") {
  Tape<float> t;
  const float xs[4] = {-1.5f, -0.25f, 0.5f, 2.0f};
  Var<float> x = t.constant({4}, xs);
  Var<float> c = ad::clamp(x, -1.0, 1.0);
  Var<float> l = ad::leaky_relu(x, 0.2);
  for (int i = 0; i < 4; ++i) {
    CHECK(c.data()[i] == doctest::Approx(std::min(1.0f, std::max(-1.0f, xs[i]))));
    CHECK(l.data()[i] == doctest::Approx(xs[i] > 0 ? xs[i] : 0.2f * xs[i]));
  }
}

TEST_CASE("abs and relu have zero gradient at zero, as PyTorch") {
  Tape<double> t;
  const double z[2] = {0.0, 0.0};
  Var<double> x = t.leaf({2}, z);
  Var<double> y = ad::abs(x) + ad::relu(x);
  const double seed[2] = {1, 1};
  t.backward(y, seed);
  CHECK(x.grad()[0] == 0.0);
  CHECK(x.grad()[1] == 0.0);
}

TEST_CASE("a shape mismatch names the op and both shapes") {
  Tape<float> t;
  Var<float> a = t.constant({2, 3}, 1.0f);
  Var<float> b = t.constant({4}, 1.0f);
  try {
    (void)ad::add(a, b);
    FAIL("expected a shape error");
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    CHECK(msg.find("add") != std::string::npos);
    CHECK(msg.find("[2,3]") != std::string::npos);
    CHECK(msg.find("[4]") != std::string::npos);
  }
}
