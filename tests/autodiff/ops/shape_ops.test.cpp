#include <doctest/doctest.h>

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

constexpr int32_t kIdx[5] = {2, 0, 2, 3, 2};  // repeats: the gradient must accumulate
constexpr int32_t kGatherIdx[2 * 2 * 3] = {0, 3, 1, 3, 3, 0, 2, 2, 0, 1, 0, 3};

UKMD_GRAD_CASE("reshape",
               [](Tape<double>&, Args x) {
                 return ad::reshape(x[0], {4, 6});
               },
               {rand_input({2, 3, 4}, 301)});
UKMD_GRAD_CASE("slice", [](Tape<double>&, Args x) { return ad::slice(x[0], 1, 1, 3); }, {rand_input({2, 4, 3}, 302)});
UKMD_GRAD_CASE("slice negative range, last axis", [](Tape<double>&, Args x) { return ad::slice(x[0], -1, -2, 3); },
               {rand_input({4, 3}, 303)});
UKMD_GRAD_CASE("concat",
               [](Tape<double>&, Args x) {
                 return ad::concat({x[0], x[1], x[2]}, 1);
               },
               {rand_input({2, 1, 3}, 304), rand_input({2, 3, 3}, 305), rand_input({2, 2, 3}, 306, -1, 1, false)});
UKMD_GRAD_CASE("concat input used twice",
               [](Tape<double>&, Args x) {
                 return ad::concat({x[0], x[1], x[0]}, -1);
               },
               {rand_input({3, 2}, 307), rand_input({3, 1}, 308)});
UKMD_GRAD_CASE("index_select with repeats", [](Tape<double>&, Args x) { return ad::index_select(x[0], 1, kIdx); },
               {rand_input({2, 4, 3}, 309)});
UKMD_GRAD_CASE("gather",
               [](Tape<double>&, Args x) {
                 return ad::gather(x[0], 1, kGatherIdx, {2, 2, 3});
               },
               {rand_input({2, 4, 3}, 310)});
UKMD_GRAD_CASE("expand [3] -> [2,4,3]",
               [](Tape<double>&, Args x) {
                 return ad::expand(x[0], {2, 4, 3});
               },
               {rand_input({3}, 311)});
UKMD_GRAD_CASE("expand middle [2,1,3] -> [2,4,3], used twice",
               [](Tape<double>&, Args x) {
                 return ad::expand(x[0], {2, 4, 3}) * x[0];
               },
               {rand_input({2, 1, 3}, 312)});

std::vector<double> iota(int64_t n) {
  std::vector<double> v(n);
  for (int64_t i = 0; i < n; ++i) v[i] = double(i);
  return v;
}
}  // namespace

TEST_CASE("shape ops move the right elements") {
  Tape<double> t;
  const auto v = iota(24);
  Var<double> x = t.constant({2, 3, 4}, v.data());  // x[a,b,c] = 12a + 4b + c
  CHECK(ad::reshape(x, {6, 4}).data()[13] == 13);

  Var<double> s = ad::slice(x, 2, 1, 3);
  REQUIRE(s.shape() == Shape{2, 3, 2});
  CHECK(s.data()[0] == 1);
  CHECK(s.data()[11] == 12 + 8 + 2);

  Var<double> c = ad::concat({x, ad::slice(x, 1, 0, 1)}, 1);
  REQUIRE(c.shape() == Shape{2, 4, 4});
  CHECK(c.data()[(1 * 4 + 3) * 4 + 2] == 12 + 2);  // row 3 of batch 1 is row 0 of batch 1

  const int32_t idx[3] = {3, 3, 0};
  Var<double> is = ad::index_select(x, -1, idx);
  REQUIRE(is.shape() == Shape{2, 3, 3});
  CHECK(is.data()[0] == 3);
  CHECK(is.data()[1] == 3);
  CHECK(is.data()[5] == 4);  // x[0,1,0]

  const int32_t gi[2 * 3 * 1] = {0, 1, 2, 3, 0, 1};  // gather one column per row
  Var<double> g = ad::gather(x, 2, gi, {2, 3, 1});
  REQUIRE(g.shape() == Shape{2, 3, 1});
  for (int r = 0; r < 6; ++r) CHECK(g.data()[r] == 4 * r + gi[r]);

  Var<double> e = ad::expand(ad::slice(x, 1, 2, 3), {2, 3, 4});
  CHECK(e.data()[4] == 8);
  CHECK(e.data()[12 + 1] == 12 + 8 + 1);
}

TEST_CASE("index_select accumulates the gradient of repeated indices") {
  Tape<double> t;
  const double v[3] = {1, 2, 3};
  Var<double> x = t.leaf({3}, v);
  const int32_t idx[4] = {1, 1, 1, 0};
  t.backward(ad::sum(ad::index_select(x, 0, idx)));
  CHECK(x.grad()[0] == 1);
  CHECK(x.grad()[1] == 3);
  CHECK(x.grad()[2] == 0);
}

TEST_CASE("shape op errors name the op and the shapes") {
  Tape<float> t;
  Var<float> x = t.constant({2, 3}, 1.f), y = t.constant({3, 3}, 1.f);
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
  expect_error([&] { (void)ad::reshape(x, {4, 2}); }, "reshape", "[2,3]", "[4,2]");
  expect_error([&] { (void)ad::concat({x, y}, 1); }, "concat", "[2,3]", "[3,3]");
  expect_error([&] { (void)ad::expand(y, {2, 3}); }, "expand", "[3,3]", "[2,3]");
  expect_error([&] { (void)ad::slice(x, 1, 2, 5); }, "slice", "[2,3]", "[2, 5)");
  const int32_t bad[1] = {3};
  expect_error([&] { (void)ad::index_select(x, 1, bad); }, "index_select", "[2,3]", "index 3");
}
