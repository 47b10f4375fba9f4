// max_over_points: PointNet's symmetric pooling, the per-channel maximum over the points of
// each item. Forward keeps the argmax (the first index on ties) and backward routes each
// gradient to that one point, like torch.max(x, dim).
#pragma once

#include "ukmd/autodiff/tape.h"

namespace ukmd::nn {

// x [b, n, c] (n >= 1) -> [b, c].
template <class T>
ad::Var<T> max_over_points(ad::Var<T> x);

}  // namespace ukmd::nn
