// mse_loss: the mean squared error, nn.MSELoss with reduction "mean", as a composition of
// autodiff ops (sub, square, mean).
#pragma once

#include "ukmd/autodiff/ops/elementwise.h"
#include "ukmd/autodiff/ops/reduce.h"

namespace ukmd::nn {

// pred and target of the same shape -> [] = mean((pred - target)^2).
template <class T>
ad::Var<T> mse_loss(ad::Var<T> pred, ad::Var<T> target) {
  return ad::mean(ad::square(ad::sub(pred, target)));
}

}  // namespace ukmd::nn
