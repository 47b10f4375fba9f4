// Reductions: sum, mean, max and min over all elements (-> a scalar of shape []) or along one
// axis, max/min along an axis with the index of the winning element. An axis may be negative
// (-1 is the last). keepdim keeps the reduced axis with size 1, so the result broadcasts
// back against the input.
//
// Backward: sum spreads g to every reduced element, mean spreads g/n, and max/min route g to
// the arg index only (ties go to the first index along the axis, as in PyTorch's CPU max).
// Full sums accumulate in double over fixed-size blocks combined in block order, so results
// do not depend on the thread count.
#pragma once

#include <cstdint>

#include "ukmd/autodiff/ops/shape_ops.h"
#include "ukmd/autodiff/tape.h"

namespace ukmd::ad {

// x any shape -> [].
template <class T>
Var<T> sum(Var<T> x);
template <class T>
Var<T> mean(Var<T> x);  // sum(x) / x.numel(); x must not be empty

// x [d0,..,d(r-1)] -> the same shape without dimension `axis` (or with it 1 when keepdim).
template <class T>
Var<T> sum(Var<T> x, int axis, bool keepdim = false);
template <class T>
Var<T> mean(Var<T> x, int axis, bool keepdim = false);

// The result of max/min along an axis: the values (shape as for sum(x, axis, keepdim)) and,
// for each value, the position along `axis` of the element it came from. `index` points
// into the tape's arena (values.numel() entries) and stays valid until Tape::clear().
template <class T>
struct ArgReduce {
  Var<T> values;
  const int32_t* index = nullptr;
};

template <class T>
ArgReduce<T> max(Var<T> x, int axis, bool keepdim = false);
template <class T>
ArgReduce<T> min(Var<T> x, int axis, bool keepdim = false);

// x any non-empty shape -> []: the largest (smallest) element, its gradient to the first one
// in memory order (max / min along the single axis of x reshaped flat).
template <class T>
Var<T> max(Var<T> x) {
  return max(reshape(x, Shape{x.numel()}), 0).values;
}
template <class T>
Var<T> min(Var<T> x) {
  return min(reshape(x, Shape{x.numel()}), 0).values;
}

}  // namespace ukmd::ad
