// mse_loss: the mean squared error, nn.MSELoss with reduction "mean".
#pragma once

#include "ukmd/autodiff/tape.h"

namespace ukmd::nn {

// pred and target of the same shape (any) -> [] = mean((pred - target)^2).
// d/dpred = 2 (pred - target) / numel, and the negative of that for target.
template <class T>
ad::Var<T> mse_loss(ad::Var<T> pred, ad::Var<T> target);

}  // namespace ukmd::nn
