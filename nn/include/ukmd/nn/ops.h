// Every nn op, and the list of their names: the nn gradient-check suite asserts that each
// name is recorded by at least one checked case (as autodiff/ops.h does for its ops).
// The plain layers compose autodiff ops: Linear and the kernel-1 Conv1d are ad::linear,
// LeakyReLU is ad::leaky_relu, the max over points is ad::max(x, 1).
#pragma once

#include "ukmd/nn/batch_norm.h"
#include "ukmd/nn/fused.h"
#include "ukmd/nn/loss.h"

namespace ukmd::nn {

inline constexpr const char* kOpNames[] = {"batch_norm", "dense_bn_lrelu", "dense_bn_lrelu_max"};

}  // namespace ukmd::nn
