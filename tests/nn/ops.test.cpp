// Gradient-check cases for the nn ops (run by gradcheck.test.cpp), plus shape errors.
#include <doctest/doctest.h>

#include <memory>

#include "grad_registry.h"
#include "ukmd/nn/ops.h"
#include "ukmd/nn/pointnet.h"

using namespace ukmd;
using ad::Shape;
using ad::Tape;
using ad::Var;
using Args = std::span<const Var<double>>;
using test::rand_input;

namespace {

// Fixed running statistics for eval-mode cases (constants of the graph).
nn::BatchNormStats<double> fixed_stats(int64_t c) {
  nn::BatchNormStats<double> s(c);
  for (int64_t j = 0; j < c; ++j) s.mean[j] = 0.1 * double(j) - 0.2, s.var[j] = 0.5 + 0.3 * double(j);
  return s;
}

// In training mode the gradient of the dense bias ahead of a BatchNorm is exactly zero, and
// the central difference returns rounding noise (~1e-9): a larger denominator floor keeps
// that noise from reading as a relative error.
const ad::GradCheckOptions kBiasNoise{.floor = 1e-2};

ad::GradInput positive(const Shape& s, uint64_t seed) { return rand_input(s, seed, 0.5, 1.5); }

UKMD_GRAD_CASE("batch_norm train [b,c]",
               [](Tape<double>&, Args x) { return nn::batch_norm(x[0], x[1], x[2], nn::Mode::kTrain, nullptr); },
               {rand_input({5, 3}, 20), positive({3}, 21), rand_input({3}, 22)});
UKMD_GRAD_CASE("batch_norm train [b,n,c]",
               [](Tape<double>&, Args x) { return nn::batch_norm(x[0], x[1], x[2], nn::Mode::kTrain, nullptr); },
               {rand_input({2, 4, 3}, 23), positive({3}, 24), rand_input({3}, 25)});
UKMD_GRAD_CASE("batch_norm eval [b,n,c]",
               [](Tape<double>&, Args x) {
                 nn::BatchNormStats<double> s = fixed_stats(3);
                 return nn::batch_norm(x[0], x[1], x[2], nn::Mode::kEval, &s);
               },
               {rand_input({2, 4, 3}, 26), positive({3}, 27), rand_input({3}, 28)});

UKMD_GRAD_CASE(
    "dense_bn_lrelu train [b,n,in]",
    [](Tape<double>&, Args x) {
      return nn::dense_bn_lrelu(x[0], x[1], x[2], x[3], x[4], nn::Mode::kTrain, nullptr, 0.2);
    },
    {rand_input({2, 5, 3}, 40), rand_input({4, 3}, 41), rand_input({4}, 42), positive({4}, 43), rand_input({4}, 44)},
    kBiasNoise);
UKMD_GRAD_CASE(
    "dense_bn_lrelu train [b,in]",
    [](Tape<double>&, Args x) {
      return nn::dense_bn_lrelu(x[0], x[1], x[2], x[3], x[4], nn::Mode::kTrain, nullptr, 0.2);
    },
    {rand_input({6, 5}, 45), rand_input({3, 5}, 46), rand_input({3}, 47), rand_input({3}, 48), rand_input({3}, 49)},
    kBiasNoise);
UKMD_GRAD_CASE("dense_bn_lrelu eval",
               [](Tape<double>&, Args x) {
                 nn::BatchNormStats<double> s = fixed_stats(4);
                 return nn::dense_bn_lrelu(x[0], x[1], x[2], x[3], x[4], nn::Mode::kEval, &s, 0.2);
               },
               {rand_input({2, 5, 3}, 50), rand_input({4, 3}, 51), rand_input({4}, 52), positive({4}, 53),
                rand_input({4}, 54)});
UKMD_GRAD_CASE(
    "dense_bn_lrelu_max train",
    [](Tape<double>&, Args x) {
      return nn::dense_bn_lrelu_max(x[0], x[1], x[2], x[3], x[4], nn::Mode::kTrain, nullptr, 0.2);
    },
    {rand_input({3, 7, 3}, 60), rand_input({4, 3}, 61), rand_input({4}, 62), rand_input({4}, 63), rand_input({4}, 64)},
    kBiasNoise);
// Several row blocks and items that straddle sub-block boundaries (130 rows per item).
UKMD_GRAD_CASE(
    "dense_bn_lrelu_max train, many rows",
    [](Tape<double>&, Args x) {
      return nn::dense_bn_lrelu_max(x[0], x[1], x[2], x[3], x[4], nn::Mode::kTrain, nullptr, 0.2);
    },
    {rand_input({3, 130, 2}, 65), rand_input({3, 2}, 66), rand_input({3}, 67), positive({3}, 68), rand_input({3}, 69)},
    kBiasNoise);
UKMD_GRAD_CASE("dense_bn_lrelu_max eval",
               [](Tape<double>&, Args x) {
                 nn::BatchNormStats<double> s = fixed_stats(4);
                 return nn::dense_bn_lrelu_max(x[0], x[1], x[2], x[3], x[4], nn::Mode::kEval, &s, 0.2);
               },
               {rand_input({2, 6, 3}, 70), rand_input({4, 3}, 71), rand_input({4}, 72), rand_input({4}, 73),
                rand_input({4}, 74)});

// Whole encoders (small widths), gradient with respect to the input points. The encoder must
// outlive the tape (its Parameters are used in place), so the function owns it.
ad::GradFunction small_encoder(bool fused, nn::PointNetVariant v) {
  nn::PointNetConfig c;
  c.point_widths = {5, 6, 7};
  c.head_widths = {4};
  c.out_dim = 3;
  c.fused = fused;
  c.variant = v;
  Rng rng(7);
  auto enc = std::make_shared<nn::PointNetEncoder<double>>(c, rng);
  return [enc](Tape<double>& t, Args x) { return (*enc)(t, x[0], nn::Mode::kTrain); };
}
UKMD_GRAD_CASE("PointNet encoder, fused", small_encoder(true, nn::PointNetVariant::kCode), {rand_input({3, 6, 4}, 80)});
UKMD_GRAD_CASE("PointNet encoder, composed", small_encoder(false, nn::PointNetVariant::kCode),
               {rand_input({3, 6, 4}, 81)});
UKMD_GRAD_CASE("PointNet encoder, paper variant", small_encoder(true, nn::PointNetVariant::kPaper),
               {rand_input({3, 6, 4}, 82)});

}  // namespace

TEST_CASE("nn ops reject bad shapes with the op's name") {
  Tape<float> t;
  Var<float> x = t.constant({2, 3, 4}, 1.0f);
  Var<float> W = t.constant({5, 3}, 1.0f);
  Var<float> b = t.constant({5}, 0.0f);
  Var<float> g = t.constant({4}, 1.0f);
  CHECK_THROWS_WITH_AS(nn::batch_norm(x, g, b, nn::Mode::kTrain, nullptr), doctest::Contains("beta must be [4]"),
                       std::invalid_argument);
  CHECK_THROWS_WITH_AS(nn::batch_norm(x, g, g, nn::Mode::kEval, nullptr),
                       doctest::Contains("eval mode needs running statistics"), std::invalid_argument);
  Var<float> one = t.constant({1, 4}, 1.0f);
  CHECK_THROWS_WITH_AS(nn::batch_norm(one, g, g, nn::Mode::kTrain, nullptr),
                       doctest::Contains("more than 1 value per channel"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(nn::dense_bn_lrelu(x, W, b, b, b, nn::Mode::kTrain, nullptr, 0.2),
                       doctest::Contains("[nn] dense_bn_lrelu: x [2,3,4] and W [5,3]"), std::invalid_argument);
  Var<float> W4 = t.constant({5, 4}, 1.0f);
  CHECK_THROWS_WITH_AS(nn::dense_bn_lrelu_max(one, W4, b, b, b, nn::Mode::kTrain, nullptr, 0.2),
                       doctest::Contains("x must be [b, n, in]"), std::invalid_argument);
  CHECK_THROWS_WITH_AS(nn::dense_bn_lrelu(x, W4, b, b, b, nn::Mode::kTrain, nullptr, -1.0),
                       doctest::Contains("slope must be >= 0"), std::invalid_argument);
}
