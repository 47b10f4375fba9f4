// batch_norm: BatchNorm1d over the last (channel) dimension, PyTorch's semantics. Features
// are channels-last, so both shapes BatchNorm1d sees in PyTorch, [b, c] and [b, c, n], are
// here [rows, c] with rows = every leading dimension together: [b, c] normalises over b and
// [b, n, c] over b*n, exactly as PyTorch does for [b, c] and [b, c, n].
//
// Training mode: per-channel batch mean and biased variance (divide by rows),
//   y = gamma (x - mean) / sqrt(var + eps) + beta,
// and, when running statistics are given, the PyTorch update
//   running_mean <- (1 - momentum) running_mean + momentum mean,
//   running_var  <- (1 - momentum) running_var  + momentum var * rows / (rows - 1)
// (PyTorch stores the UNBIASED variance in running_var while normalising with the biased
// one). Eval mode normalises with the running statistics, which are constants of the graph.
// Training needs rows > 1, as in PyTorch.
#pragma once

#include <cstdint>
#include <type_traits>
#include <vector>

#include "ukmd/autodiff/tape.h"

namespace ukmd::nn {

enum class Mode { kTrain, kEval };

struct BatchNormOptions {
  double eps = 1e-5;
  double momentum = 0.1;
};

// Running statistics of one BatchNorm layer: mean [c] starts at 0, var [c] at 1 (PyTorch).
// They live outside the tape; a training-mode forward updates them in place.
template <class T>
struct BatchNormStats {
  std::vector<T> mean, var;
  int64_t batches_tracked = 0;
  BatchNormStats() = default;
  explicit BatchNormStats(int64_t c) : mean(c, T(0)), var(c, T(1)) {}
  int64_t channels() const { return static_cast<int64_t>(mean.size()); }
};

// x [..., c] (rank >= 2), gamma [c], beta [c] -> [..., c].
// kTrain: running may be null (no update). kEval: running is required and is not changed.
template <class T>
ad::Var<T> batch_norm(ad::Var<T> x, ad::Var<T> gamma, ad::Var<T> beta, Mode mode,
                      std::type_identity_t<BatchNormStats<T>>* running, const BatchNormOptions& opt = {});

}  // namespace ukmd::nn
