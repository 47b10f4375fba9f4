// Every nn op, and the list of their names: the nn gradient-check suite asserts that each
// name is recorded by at least one checked case (as autodiff/ops.h does for its ops).
#pragma once

#include "ukmd/nn/batch_norm.h"
#include "ukmd/nn/dense.h"
#include "ukmd/nn/fused.h"
#include "ukmd/nn/loss.h"
#include "ukmd/nn/max_pool.h"

namespace ukmd::nn {

inline constexpr const char* kOpNames[] = {
    "dense", "batch_norm", "max_over_points", "dense_bn_lrelu", "dense_bn_lrelu_max", "mse_loss",
};

}  // namespace ukmd::nn
