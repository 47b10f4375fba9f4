#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "grad_registry.h"
#include "ukmd/autodiff/ops.h"
#include "ukmd/engine/rng.h"

using namespace ukmd;
using ad::Shape;
using ad::Tape;
using ad::Var;
using Args = std::span<const Var<double>>;

namespace {
using test::rand_input;

#define BIN_CASE(name, expr, sa, sb)                               \
  UKMD_GRAD_CASE(name, [](Tape<double>&, Args x) { return expr; }, \
                 {rand_input(sa, __LINE__), rand_input(sb, __LINE__ + 500)})

BIN_CASE("matmul [m,k]x[k,n]", ad::matmul(x[0], x[1]), Shape({3, 4}), Shape({4, 2}));
BIN_CASE("matmul batched", ad::matmul(x[0], x[1]), Shape({2, 3, 4}), Shape({2, 4, 5}));
BIN_CASE("matmul broadcast [b,m,k]x[k,n]", ad::matmul(x[0], x[1]), Shape({2, 3, 4}), Shape({4, 2}));
UKMD_GRAD_CASE("matmul input used twice (A A^T A)",
               [](Tape<double>&, Args x) { return ad::matmul(ad::matmul(x[0], ad::transpose(x[0], 0, 1)), x[0]); },
               {rand_input({3, 4}, 201)});
UKMD_GRAD_CASE("linear [b,n,in]", [](Tape<double>&, Args x) { return ad::linear(x[0], x[1], x[2]); },
               {rand_input({2, 3, 4}, 202), rand_input({5, 4}, 203), rand_input({5}, 204)});
UKMD_GRAD_CASE("linear without bias, constant input", [](Tape<double>&, Args x) { return ad::linear(x[0], x[1]); },
               {rand_input({6, 3}, 205, -1, 1, false), rand_input({2, 3}, 206)});
UKMD_GRAD_CASE("transpose", [](Tape<double>&, Args x) { return ad::transpose(x[0], 0, -1); },
               {rand_input({2, 3, 4}, 207)});
UKMD_GRAD_CASE("transpose rank 4 middle", [](Tape<double>&, Args x) { return ad::transpose(x[0], 1, 2); },
               {rand_input({2, 3, 4, 2}, 208)});
BIN_CASE("dot", ad::dot(x[0], x[1]), Shape({4, 3}), Shape({4, 3}));
BIN_CASE("dot broadcast [b,n,3].[3]", ad::dot(x[0], x[1]), Shape({2, 4, 3}), Shape({3}));
BIN_CASE("cross", ad::cross(x[0], x[1]), Shape({5, 3}), Shape({5, 3}));
BIN_CASE("cross broadcast [3]x[b,n,3]", ad::cross(x[0], x[1]), Shape({3}), Shape({2, 4, 3}));
UKMD_GRAD_CASE("cross input used twice (a x (a x b))",
               [](Tape<double>&, Args x) { return ad::cross(x[0], ad::cross(x[0], x[1])); },
               {rand_input({4, 3}, 209), rand_input({4, 3}, 210)});
UKMD_GRAD_CASE("norm", [](Tape<double>&, Args x) { return ad::norm(x[0]); }, {rand_input({2, 4, 3}, 211)});
UKMD_GRAD_CASE("normalize", [](Tape<double>&, Args x) { return ad::normalize(x[0]); }, {rand_input({5, 3}, 212)});
UKMD_GRAD_CASE("normalize then dot with itself (input used twice)",
               [](Tape<double>&, Args x) { return ad::dot(ad::normalize(x[0]), x[0]); }, {rand_input({5, 4}, 213)});

std::vector<double> rand_vec(int64_t n, uint64_t seed) {
  Rng rng(seed);
  std::vector<double> v(n);
  for (double& e : v) e = rng.uniform(-1, 1);
  return v;
}
}  // namespace

TEST_CASE("matmul matches naive loops, batched and broadcast") {
  Tape<double> t;
  const int b = 3, m = 4, k = 5, n = 2;
  const auto av = rand_vec(b * m * k, 1), bv = rand_vec(b * k * n, 2);
  Var<double> A = t.constant({b, m, k}, av.data());
  Var<double> B = t.constant({b, k, n}, bv.data());
  Var<double> B2 = t.constant({k, n}, bv.data());  // the first batch of B, shared
  Var<double> C = ad::matmul(A, B), C2 = ad::matmul(A, B2);
  REQUIRE(C.shape() == Shape{b, m, n});
  REQUIRE(C2.shape() == Shape{b, m, n});
  for (int bi = 0; bi < b; ++bi)
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < n; ++j) {
        double s = 0, s2 = 0;
        for (int l = 0; l < k; ++l) {
          s += av[(bi * m + i) * k + l] * bv[(bi * k + l) * n + j];
          s2 += av[(bi * m + i) * k + l] * bv[l * n + j];
        }
        CHECK(C.data()[(bi * m + i) * n + j] == doctest::Approx(s));
        CHECK(C2.data()[(bi * m + i) * n + j] == doctest::Approx(s2));
      }
}

TEST_CASE("linear equals matmul with the transposed weight plus bias") {
  Tape<float> t;
  std::vector<float> xv(6 * 4), wv(3 * 4), bv = {0.5f, -1.f, 2.f};
  for (size_t i = 0; i < xv.size(); ++i) xv[i] = std::sin(float(i));
  for (size_t i = 0; i < wv.size(); ++i) wv[i] = std::cos(float(i));
  Var<float> x = t.constant({2, 3, 4}, xv.data()), w = t.constant({3, 4}, wv.data()), b = t.constant({3}, bv.data());
  Var<float> y = ad::linear(x, w, b);
  Var<float> y2 = ad::matmul(x, ad::transpose(w, 0, 1)) + b;
  REQUIRE(y.shape() == Shape{2, 3, 3});
  for (int i = 0; i < 18; ++i) CHECK(y.data()[i] == doctest::Approx(y2.data()[i]).epsilon(1e-5));
}

TEST_CASE("transpose, dot, cross and norm match closed forms") {
  Tape<double> t;
  const double av[6] = {1, 2, 3, 4, 5, 6};
  Var<double> a = t.constant({2, 3}, av);
  Var<double> at = ad::transpose(a, 0, 1);
  REQUIRE(at.shape() == Shape{3, 2});
  CHECK(at.data()[1] == 4);
  CHECK(at.data()[2] == 2);
  const double ex[3] = {1, 0, 0}, ey[3] = {0, 1, 0};
  Var<double> c = ad::cross(t.constant({3}, ex), t.constant({3}, ey));
  CHECK(c.data()[0] == 0);
  CHECK(c.data()[1] == 0);
  CHECK(c.data()[2] == 1);  // x cross y = z, right-handed
  Var<double> d = ad::dot(a, t.constant({3}, ey));
  REQUIRE(d.shape() == Shape{2});
  CHECK(d.data()[1] == 5);
  Var<double> nrm = ad::norm(a);
  CHECK(nrm.data()[0] == doctest::Approx(std::sqrt(14.0)));
  Var<double> u = ad::normalize(a);
  CHECK(ad::norm(u).data()[1] == doctest::Approx(1.0));
}

TEST_CASE("norm has gradient 0 at 0 and normalize keeps zero finite") {
  Tape<double> t;
  const double z[3] = {0, 0, 0};
  Var<double> x = t.leaf({1, 3}, z);
  Var<double> y = ad::sum(ad::norm(x)) + ad::sum(ad::normalize(x));
  t.backward(y);
  for (int i = 0; i < 3; ++i) {
    CHECK(std::isfinite(x.grad()[i]));
    CHECK(ad::normalize(x).data()[i] == 0.0);
  }
}

TEST_CASE("linalg shape errors name the op and both shapes") {
  Tape<float> t;
  auto expect_error = [](auto&& f, const char* op, const char* s1, const char* s2) {
    try {
      f();
      FAIL("expected an error");
    } catch (const std::invalid_argument& e) {
      const std::string msg = e.what();
      CHECK_MESSAGE(msg.find(op) != std::string::npos, msg);
      CHECK_MESSAGE(msg.find(s1) != std::string::npos, msg);
      CHECK_MESSAGE(msg.find(s2) != std::string::npos, msg);
    }
  };
  Var<float> a = t.constant({2, 3}, 1.f), b = t.constant({4, 2}, 1.f), v = t.constant({5, 3}, 1.f);
  expect_error([&] { (void)ad::matmul(a, b); }, "matmul", "[2,3]", "[4,2]");
  expect_error([&] { (void)ad::linear(a, b); }, "linear", "[2,3]", "[4,2]");
  expect_error([&] { (void)ad::dot(a, b); }, "dot", "[2,3]", "[4,2]");
  expect_error([&] { (void)ad::dot(a, v); }, "dot", "[2,3]", "[5,3]");
  expect_error([&] { (void)ad::cross(b, b); }, "cross", "[4,2]", "[4,2]");
}
