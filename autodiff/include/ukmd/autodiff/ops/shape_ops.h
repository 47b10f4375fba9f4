// Shape ops: they move values without arithmetic. Every op copies into its own node (no
// views), so an output never aliases an input. Backward scatters the gradient back with +=:
// a repeated index in index_select or gather receives the sum of its gradients, and a
// stretched dimension of expand receives the sum over the stretch.
// Axes may be negative (-1 is the last). Index arrays are int32 and are copied onto the tape.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <span>

#include "ukmd/autodiff/tape.h"

namespace ukmd::ad {

// x any shape -> `shape`, with the same number of elements (row-major order kept).
template <class T>
Var<T> reshape(Var<T> x, const Shape& shape);

// x [.., n, ..] -> [.., end-begin, ..]: elements begin <= i < end along `axis`.
// begin and end may be negative (counted from n); after that 0 <= begin <= end <= n.
template <class T>
Var<T> slice(Var<T> x, int axis, int64_t begin, int64_t end);

// xs[i] all of one shape except along `axis` -> their concatenation along `axis`.
template <class T>
Var<T> concat(std::span<const Var<T>> xs, int axis);
template <class T>
Var<T> concat(std::initializer_list<Var<T>> xs, int axis) {
  return concat(std::span<const Var<T>>(xs.begin(), xs.size()), axis);
}

// x [.., n, ..], indices[k] in [0, n) -> [.., k, ..]: y[.., j, ..] = x[.., indices[j], ..]
// (torch.index_select). Repeated indices are allowed.
template <class T>
Var<T> index_select(Var<T> x, int axis, std::span<const int32_t> indices);

// torch.gather: `index` has x's shape except along `axis` (any size k there) and the result
// has index's shape: y[.., j, ..] = x[.., index[.., j, ..], ..] along `axis`, element by element.
template <class T>
Var<T> gather(Var<T> x, int axis, std::span<const int32_t> index, const Shape& index_shape);

// x -> `shape`, to which x broadcasts (NumPy rules); a materialised copy.
template <class T>
Var<T> expand(Var<T> x, const Shape& shape);

}  // namespace ukmd::ad
