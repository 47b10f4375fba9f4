// Private: batch-statistics bookkeeping shared by batch_norm and the fused dense_bn_lrelu.
#pragma once

#include <cmath>
#include <vector>

#include "kernel_util.h"
#include "ukmd/engine/check.h"
#include "ukmd/nn/batch_norm.h"

namespace ukmd::nn::detail {

// Per outer block (count, mean[c], M2[c]) accumulators, merged in block order by finish().
struct BlockStats {
  int64_t blocks = 0, c = 0;
  std::vector<double> n, mean, m2;
  BlockStats(int64_t nb, int64_t channels)
      : blocks(nb), c(channels), n(nb, 0.0), mean(nb * channels, 0.0), m2(nb * channels, 0.0) {}
  double* mean_of(int64_t i) { return mean.data() + i * c; }
  double* m2_of(int64_t i) { return m2.data() + i * c; }

  // Writes the batch mean and 1/sqrt(var_biased + eps) (c values each) and applies the
  // PyTorch running-statistics update (unbiased variance) when running is non-null.
  template <class T>
  void finish(double eps, double momentum, BatchNormStats<T>* running, T* mean_out, T* istd_out) const {
    for (int64_t j = 0; j < c; ++j) {
      double nn = 0, mm = 0, qq = 0;
      for (int64_t i = 0; i < blocks; ++i) chan_merge(nn, mm, qq, n[i], mean[i * c + j], m2[i * c + j]);
      const double var = qq / nn;
      mean_out[j] = static_cast<T>(mm);
      istd_out[j] = static_cast<T>(1.0 / std::sqrt(var + eps));
      if (running) {
        const double unbiased = qq / (nn - 1);
        running->mean[j] = static_cast<T>((1 - momentum) * double(running->mean[j]) + momentum * mm);
        running->var[j] = static_cast<T>((1 - momentum) * double(running->var[j]) + momentum * unbiased);
      }
    }
    if (running) ++running->batches_tracked;
  }
};

// Shared argument checks: gamma and beta [c]; running stats sized c when given.
template <class T>
void check_bn_args(const char* op, const ad::Shape& gamma, const ad::Shape& beta, int64_t c, Mode mode,
                   const BatchNormStats<T>* running, int64_t rows) {
  UKMD_CHECK(gamma == ad::Shape({c}), "[nn] " << op << ": gamma must be [" << c << "], got " << gamma.str());
  UKMD_CHECK(beta == ad::Shape({c}), "[nn] " << op << ": beta must be [" << c << "], got " << beta.str());
  if (mode == Mode::kEval) UKMD_CHECK(running, "[nn] " << op << ": eval mode needs running statistics");
  if (running)
    UKMD_CHECK(
        running->channels() == c && static_cast<int64_t>(running->var.size()) == c,
        "[nn] " << op << ": running statistics have " << running->channels() << " channels, the layer has " << c);
  if (mode == Mode::kTrain)
    UKMD_CHECK(rows > 1, "[nn] " << op << ": training needs more than 1 value per channel, got " << rows << " rows");
}

}  // namespace ukmd::nn::detail
