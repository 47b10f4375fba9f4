#include "ukmd/autodiff/ops/shape_ops.h"

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "axis_util.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::ad {
namespace {

using detail::axis_view;
using detail::AxisView;
using detail::for_each_strided;
using detail::normalize_axis;
using detail::shape_error;
using detail::StridedView;

constexpr int64_t kParallelMin = 1 << 15;

// ---- reshape: y = x (same order);  dx += g ----
template <class T>
void copy_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const T* g = n.grad;
  T* gx = in.grad;
  parallel_chunks(
      0, n.numel(),
      [&](int64_t b, int64_t e, int) {
        for (int64_t i = b; i < e; ++i) gx[i] += g[i];
      },
      kParallelMin);
}

template <class T>
Var<T> reshape_impl(Var<T> x, const Shape& shape) {
  Tape<T>& t = tape_of<T>("reshape", {x});
  if (shape.numel() != x.numel()) shape_error("reshape", "cannot reshape " + x.shape().str() + " to " + shape.str());
  const uint32_t id = t.add_node("reshape", shape, {x}, &copy_backward<T>);
  Node<T>& n = t.node(id);
  if (n.numel() > 0) std::memcpy(n.value, t.input(n, 0).value, sizeof(T) * static_cast<size_t>(n.numel()));
  return t.finish(id);
}

// ---- slice along an axis, x as [outer, len, inner]; ip = outer, len, inner, begin.
// y[o, j, i] = x[o, begin + j, i];  dx[o, begin + j, i] += g[o, j, i] ----
template <class T>
void slice_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const int64_t outer = n.ip[0], len = n.ip[1], inner = n.ip[2], begin = n.ip[3];
  const int64_t w = n.numel() / std::max<int64_t>(1, outer);  // (end - begin) * inner
  for (int64_t o = 0; o < outer; ++o) {
    const T* g = n.grad + o * w;
    T* gx = in.grad + (o * len + begin) * inner;
    for (int64_t i = 0; i < w; ++i) gx[i] += g[i];
  }
}

template <class T>
Var<T> slice_impl(Var<T> x, int axis, int64_t begin, int64_t end) {
  const char* op = "slice";
  Tape<T>& t = tape_of<T>(op, {x});
  const int a = normalize_axis(op, x.shape(), axis);
  const AxisView v = axis_view(x.shape(), a);
  const int64_t b = begin < 0 ? begin + v.n : begin, e = end < 0 ? end + v.n : end;
  if (b < 0 || b > e || e > v.n)
    shape_error(op, "range [" + std::to_string(begin) + ", " + std::to_string(end) + ") along axis " +
                        std::to_string(axis) + " is outside shape " + x.shape().str());
  Shape out = x.shape();
  out.dims[a] = e - b;
  const uint32_t id = t.add_node(op, out, {x}, &slice_backward<T>);
  Node<T>& n = t.node(id);
  n.ip[0] = v.outer, n.ip[1] = v.n, n.ip[2] = v.inner, n.ip[3] = b;
  const int64_t w = (e - b) * v.inner;
  const T* xv = t.input(n, 0).value;
  for (int64_t o = 0; o < v.outer; ++o) std::copy_n(xv + (o * v.n + b) * v.inner, w, n.value + o * w);
  return t.finish(id);
}

// ---- concat along an axis: every input viewed as [outer, len_i, inner]; ip[0] = axis.
// Output row o is the inputs' rows o laid end to end; backward copies each block back ----
template <class T>
void concat_backward(Tape<T>& t, const Node<T>& n) {
  const int a = static_cast<int>(n.ip[0]);
  const AxisView v = axis_view(n.shape, a);
  const int64_t row = v.n * v.inner;
  int64_t off = 0;
  for (uint32_t k = 0; k < n.in_count; ++k) {
    const Node<T>& in = t.input(n, k);
    const int64_t w = in.shape.dims[a] * v.inner;
    if (in.grad)
      for (int64_t o = 0; o < v.outer; ++o) {
        const T* g = n.grad + o * row + off;
        T* gx = in.grad + o * w;
        for (int64_t i = 0; i < w; ++i) gx[i] += g[i];
      }
    off += w;
  }
}

template <class T>
Var<T> concat_impl(std::span<const Var<T>> xs, int axis) {
  const char* op = "concat";
  if (xs.empty()) shape_error(op, "no inputs");
  Tape<T>* tp = xs[0].tape;
  for (const Var<T>& x : xs) (void)tape_of<T>(op, {xs[0], x});
  const Shape s0 = xs[0].shape();
  const int a = normalize_axis(op, s0, axis);
  Shape out = s0;
  out.dims[a] = 0;
  for (const Var<T>& x : xs) {
    const Shape& s = x.shape();
    bool ok = s.rank == s0.rank;
    for (int i = 0; ok && i < s.rank; ++i) ok = i == a || s.dims[i] == s0.dims[i];
    if (!ok) shape_error(op, "shapes " + s0.str() + " and " + s.str() + " differ outside axis " + std::to_string(axis));
    out.dims[a] += s.dims[a];
  }
  Tape<T>& t = *tp;
  const uint32_t id = t.add_node(op, out, xs, &concat_backward<T>);
  Node<T>& n = t.node(id);
  n.ip[0] = a;
  const AxisView v = axis_view(out, a);
  const int64_t row = v.n * v.inner;
  int64_t off = 0;
  for (uint32_t k = 0; k < n.in_count; ++k) {
    const Node<T>& in = t.input(n, k);
    const int64_t w = in.shape.dims[a] * v.inner;
    for (int64_t o = 0; o < v.outer; ++o) std::copy_n(in.value + o * w, w, n.value + o * row + off);
    off += w;
  }
  return t.finish(id);
}

// ---- index_select: ip = outer, len, inner, k; idx = the k indices.
// y[o, j, i] = x[o, idx[j], i];  dx[o, idx[j], i] += g[o, j, i] (serial: repeats accumulate) ----
template <class T>
void index_select_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const int64_t outer = n.ip[0], len = n.ip[1], inner = n.ip[2], k = n.ip[3];
  for (int64_t o = 0; o < outer; ++o)
    for (int64_t j = 0; j < k; ++j) {
      const T* g = n.grad + (o * k + j) * inner;
      T* gx = in.grad + (o * len + n.idx[j]) * inner;
      for (int64_t i = 0; i < inner; ++i) gx[i] += g[i];
    }
}

void check_indices(const char* op, std::span<const int32_t> idx, int64_t len, const Shape& s, int axis) {
  for (size_t j = 0; j < idx.size(); ++j)
    if (idx[j] < 0 || idx[j] >= len)
      shape_error(op, "index " + std::to_string(idx[j]) + " at position " + std::to_string(j) +
                          " is out of range for axis " + std::to_string(axis) + " of shape " + s.str());
}

template <class T>
Var<T> index_select_impl(Var<T> x, int axis, std::span<const int32_t> indices) {
  const char* op = "index_select";
  Tape<T>& t = tape_of<T>(op, {x});
  const int a = normalize_axis(op, x.shape(), axis);
  const AxisView v = axis_view(x.shape(), a);
  check_indices(op, indices, v.n, x.shape(), axis);
  const int64_t k = static_cast<int64_t>(indices.size());
  Shape out = x.shape();
  out.dims[a] = k;
  const uint32_t id = t.add_node(op, out, {x}, &index_select_backward<T>);
  Node<T>& n = t.node(id);
  n.ip[0] = v.outer, n.ip[1] = v.n, n.ip[2] = v.inner, n.ip[3] = k;
  n.idx = t.alloc_index(k);
  std::copy(indices.begin(), indices.end(), n.idx);
  const T* xv = t.input(n, 0).value;
  T* y = n.value;
  parallel_for(
      0, v.outer * k,
      [&](int64_t r) {
        const int64_t o = r / k, j = r % k;
        std::copy_n(xv + (o * v.n + n.idx[j]) * v.inner, v.inner, y + r * v.inner);
      },
      std::max<int64_t>(1, kParallelMin / std::max<int64_t>(1, v.inner)));
  return t.finish(id);
}

// ---- gather: index shaped [outer, k, inner]; ip = outer, len, inner, k.
// y[o, j, i] = x[o, idx[o, j, i], i];  dx[o, idx[o, j, i], i] += g[o, j, i] ----
template <class T>
void gather_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const int64_t outer = n.ip[0], len = n.ip[1], inner = n.ip[2], k = n.ip[3];
  for (int64_t o = 0; o < outer; ++o)
    for (int64_t j = 0; j < k; ++j)
      for (int64_t i = 0; i < inner; ++i) {
        const int64_t r = (o * k + j) * inner + i;
        in.grad[(o * len + n.idx[r]) * inner + i] += n.grad[r];
      }
}

template <class T>
Var<T> gather_impl(Var<T> x, int axis, std::span<const int32_t> index, const Shape& index_shape) {
  const char* op = "gather";
  Tape<T>& t = tape_of<T>(op, {x});
  const Shape& s = x.shape();
  const int a = normalize_axis(op, s, axis);
  bool ok = index_shape.rank == s.rank && static_cast<int64_t>(index.size()) == index_shape.numel();
  for (int i = 0; ok && i < s.rank; ++i) ok = i == a || index_shape.dims[i] == s.dims[i];
  if (!ok)
    shape_error(op, "index of shape " + index_shape.str() + " (" + std::to_string(index.size()) +
                        " values) does not match input " + s.str() + " outside axis " + std::to_string(axis));
  const AxisView v = axis_view(s, a);
  check_indices(op, index, v.n, s, axis);
  const uint32_t id = t.add_node(op, index_shape, {x}, &gather_backward<T>);
  Node<T>& n = t.node(id);
  const int64_t k = index_shape.dims[a];
  n.ip[0] = v.outer, n.ip[1] = v.n, n.ip[2] = v.inner, n.ip[3] = k;
  n.idx = t.alloc_index(n.numel());
  std::copy(index.begin(), index.end(), n.idx);
  const T* xv = t.input(n, 0).value;
  for (int64_t o = 0; o < v.outer; ++o)
    for (int64_t j = 0; j < k; ++j)
      for (int64_t i = 0; i < v.inner; ++i) {
        const int64_t r = (o * k + j) * v.inner + i;
        n.value[r] = xv[(o * v.n + n.idx[r]) * v.inner + i];
      }
  return t.finish(id);
}

// ---- expand: y[i] = x[src(i)] with stride 0 on stretched dimensions;
// dx[src(i)] += g[i] (serial: a stretched element collects many gradients) ----
StridedView make_stretch(const Shape& in, const Shape& out) {
  StridedView m{};
  int64_t stride = 1;
  for (int k = 0; k < 4; ++k) {  // from the back
    const int64_t d_in = k < in.rank ? in.dims[in.rank - 1 - k] : 1;
    m.od[3 - k] = k < out.rank ? out.dims[out.rank - 1 - k] : 1;
    m.st[3 - k] = d_in == 1 ? 0 : stride;
    stride *= d_in;
  }
  return m;
}

template <class T>
void expand_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const T* g = n.grad;
  T* gx = in.grad;
  for_each_strided(make_stretch(in.shape, n.shape), [&](int64_t i, int64_t src) { gx[src] += g[i]; });
}

template <class T>
Var<T> expand_impl(Var<T> x, const Shape& shape) {
  const char* op = "expand";
  Tape<T>& t = tape_of<T>(op, {x});
  if (x.shape().rank > shape.rank || broadcast_shapes(x.shape(), shape, op) != shape)
    shape_error(op, "shape " + x.shape().str() + " does not broadcast to " + shape.str());
  const uint32_t id = t.add_node(op, shape, {x}, &expand_backward<T>);
  Node<T>& n = t.node(id);
  const T* xv = t.input(n, 0).value;
  T* y = n.value;
  for_each_strided(make_stretch(x.shape(), shape), [&](int64_t i, int64_t src) { y[i] = xv[src]; });
  return t.finish(id);
}

}  // namespace

template <class T>
Var<T> reshape(Var<T> x, const Shape& shape) {
  return reshape_impl(x, shape);
}
template <class T>
Var<T> slice(Var<T> x, int axis, int64_t begin, int64_t end) {
  return slice_impl(x, axis, begin, end);
}
template <class T>
Var<T> concat(std::span<const Var<T>> xs, int axis) {
  return concat_impl(xs, axis);
}
template <class T>
Var<T> index_select(Var<T> x, int axis, std::span<const int32_t> indices) {
  return index_select_impl(x, axis, indices);
}
template <class T>
Var<T> gather(Var<T> x, int axis, std::span<const int32_t> index, const Shape& index_shape) {
  return gather_impl(x, axis, index, index_shape);
}
template <class T>
Var<T> expand(Var<T> x, const Shape& shape) {
  return expand_impl(x, shape);
}

#define UKMD_INSTANTIATE(T)                                                    \
  template Var<T> reshape(Var<T>, const Shape&);                               \
  template Var<T> slice(Var<T>, int, int64_t, int64_t);                        \
  template Var<T> concat(std::span<const Var<T>>, int);                        \
  template Var<T> index_select(Var<T>, int, std::span<const int32_t>);         \
  template Var<T> gather(Var<T>, int, std::span<const int32_t>, const Shape&); \
  template Var<T> expand(Var<T>, const Shape&);
UKMD_INSTANTIATE(float)
UKMD_INSTANTIATE(double)
#undef UKMD_INSTANTIATE

}  // namespace ukmd::ad
