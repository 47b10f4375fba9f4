#include "ukmd/autodiff/ops/reduce.h"

#include <algorithm>
#include <climits>
#include <string>
#include <vector>

#include "axis_util.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::ad {
namespace {

using detail::axis_view;
using detail::AxisView;
using detail::normalize_axis;
using detail::reduced_shape;

constexpr int64_t kParallelMin = 1 << 15;  // below this the fork costs more than it saves
constexpr int64_t kSumBlock = 1 << 14;     // fixed block of a full sum: thread-count invariant

// ---- full sum / mean: y = s * sum_i x_i, s = 1 or 1/n (p[0]); dx_i = s g ----
template <class T>
void full_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const T g = n.grad[0] * T(n.p[0]);
  T* gx = in.grad;
  parallel_chunks(
      0, in.numel(),
      [&](int64_t b, int64_t e, int) {
        for (int64_t i = b; i < e; ++i) gx[i] += g;
      },
      kParallelMin);
}

template <class T>
Var<T> full_reduce(const char* op, Var<T> x, bool is_mean) {
  Tape<T>& t = tape_of<T>(op, {x});
  const int64_t numel = x.numel();
  if (is_mean && numel == 0) detail::shape_error(op, "mean of an empty tensor of shape " + x.shape().str());
  const uint32_t id = t.add_node(op, Shape{}, {x}, &full_backward<T>);
  Node<T>& n = t.node(id);
  n.p[0] = is_mean ? 1.0 / static_cast<double>(numel) : 1.0;
  const T* a = t.input(n, 0).value;
  const int64_t blocks = (numel + kSumBlock - 1) / kSumBlock;
  double acc = 0;
  if (blocks <= 1) {
    for (int64_t i = 0; i < numel; ++i) acc += static_cast<double>(a[i]);
  } else {
    std::vector<double> partial(static_cast<size_t>(blocks));
    parallel_for(
        0, blocks,
        [&](int64_t blk) {
          const int64_t b = blk * kSumBlock, e = std::min(numel, b + kSumBlock);
          double s = 0;
          for (int64_t i = b; i < e; ++i) s += static_cast<double>(a[i]);
          partial[blk] = s;
        },
        2);
    for (int64_t blk = 0; blk < blocks; ++blk) acc += partial[blk];
  }
  n.value[0] = static_cast<T>(acc * n.p[0]);
  return t.finish(id);
}

// ---- sum / mean along an axis, x viewed as [outer, len, inner]: ----
// y[o,i] = s * sum_k x[o,k,i];  dx[o,k,i] = s g[o,i]  (s = 1 or 1/len, p[0])
template <class T>
void axis_sum_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const int64_t outer = n.ip[0], len = n.ip[1], inner = n.ip[2];
  const T s = T(n.p[0]);
  const T* g = n.grad;
  T* gx = in.grad;
  parallel_for(
      0, outer,
      [&](int64_t o) {
        for (int64_t k = 0; k < len; ++k) {
          T* row = gx + (o * len + k) * inner;
          const T* gr = g + o * inner;
          for (int64_t i = 0; i < inner; ++i) row[i] += s * gr[i];
        }
      },
      std::max<int64_t>(1, kParallelMin / std::max<int64_t>(1, len * inner)));
}

template <class T>
Var<T> axis_sum(const char* op, Var<T> x, int axis, bool keepdim, bool is_mean) {
  Tape<T>& t = tape_of<T>(op, {x});
  const int a = normalize_axis(op, x.shape(), axis);
  const AxisView v = axis_view(x.shape(), a);
  if (is_mean && v.n == 0)
    detail::shape_error(op, "mean over an empty axis " + std::to_string(axis) + " of shape " + x.shape().str());
  const uint32_t id = t.add_node(op, reduced_shape(x.shape(), a, keepdim), {x}, &axis_sum_backward<T>);
  Node<T>& n = t.node(id);
  n.ip[0] = v.outer, n.ip[1] = v.n, n.ip[2] = v.inner;
  n.p[0] = is_mean ? 1.0 / static_cast<double>(v.n) : 1.0;
  const T* xs = t.input(n, 0).value;
  T* y = n.value;
  const T s = T(n.p[0]);
  parallel_for(
      0, v.outer,
      [&](int64_t o) {
        T* yr = y + o * v.inner;
        for (int64_t i = 0; i < v.inner; ++i) yr[i] = T(0);
        for (int64_t k = 0; k < v.n; ++k) {
          const T* row = xs + (o * v.n + k) * v.inner;
          for (int64_t i = 0; i < v.inner; ++i) yr[i] += row[i];
        }
        for (int64_t i = 0; i < v.inner; ++i) yr[i] *= s;
      },
      std::max<int64_t>(1, kParallelMin / std::max<int64_t>(1, v.n * v.inner)));
  return t.finish(id);
}

// ---- max / min along an axis: y[o,i] = x[o, idx[o,i], i];  dx[o, idx, i] += g[o,i] ----
template <class T>
void arg_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const int64_t outer = n.ip[0], len = n.ip[1], inner = n.ip[2];
  const T* g = n.grad;
  const int32_t* idx = n.idx;
  T* gx = in.grad;
  for (int64_t o = 0; o < outer; ++o)
    for (int64_t i = 0; i < inner; ++i) gx[(o * len + idx[o * inner + i]) * inner + i] += g[o * inner + i];
}

template <class T, bool kMax>
ArgReduce<T> arg_reduce(Var<T> x, int axis, bool keepdim) {
  const char* op = kMax ? "max" : "min";
  Tape<T>& t = tape_of<T>(op, {x});
  const int a = normalize_axis(op, x.shape(), axis);
  const AxisView v = axis_view(x.shape(), a);
  if (v.n == 0)
    detail::shape_error(op, std::string("empty axis ") + std::to_string(axis) + " of shape " + x.shape().str());
  if (v.n > INT32_MAX) detail::shape_error(op, "axis too long for int32 indices in shape " + x.shape().str());
  const uint32_t id = t.add_node(op, reduced_shape(x.shape(), a, keepdim), {x}, &arg_backward<T>);
  Node<T>& n = t.node(id);
  n.ip[0] = v.outer, n.ip[1] = v.n, n.ip[2] = v.inner;
  n.idx = t.alloc_index(v.outer * v.inner);
  const T* xs = t.input(n, 0).value;
  T* y = n.value;
  int32_t* idx = n.idx;
  parallel_for(
      0, v.outer,
      [&](int64_t o) {
        T* yr = y + o * v.inner;
        int32_t* ir = idx + o * v.inner;
        const T* base = xs + o * v.n * v.inner;
        for (int64_t i = 0; i < v.inner; ++i) yr[i] = base[i], ir[i] = 0;
        for (int64_t k = 1; k < v.n; ++k) {
          const T* row = base + k * v.inner;
          for (int64_t i = 0; i < v.inner; ++i) {
            const bool better = kMax ? row[i] > yr[i] : row[i] < yr[i];  // strict: first index wins ties
            if (better) yr[i] = row[i], ir[i] = static_cast<int32_t>(k);
          }
        }
      },
      std::max<int64_t>(1, kParallelMin / std::max<int64_t>(1, v.n * v.inner)));
  return ArgReduce<T>{t.finish(id), idx};
}

}  // namespace

template <class T>
Var<T> sum(Var<T> x) {
  return full_reduce<T>("sum", x, false);
}
template <class T>
Var<T> mean(Var<T> x) {
  return full_reduce<T>("mean", x, true);
}
template <class T>
Var<T> sum(Var<T> x, int axis, bool keepdim) {
  return axis_sum<T>("sum_axis", x, axis, keepdim, false);
}
template <class T>
Var<T> mean(Var<T> x, int axis, bool keepdim) {
  return axis_sum<T>("mean_axis", x, axis, keepdim, true);
}
template <class T>
ArgReduce<T> max(Var<T> x, int axis, bool keepdim) {
  return arg_reduce<T, true>(x, axis, keepdim);
}
template <class T>
ArgReduce<T> min(Var<T> x, int axis, bool keepdim) {
  return arg_reduce<T, false>(x, axis, keepdim);
}

#define UKMD_INSTANTIATE(T)                     \
  template Var<T> sum(Var<T>);                  \
  template Var<T> mean(Var<T>);                 \
  template Var<T> sum(Var<T>, int, bool);       \
  template Var<T> mean(Var<T>, int, bool);      \
  template ArgReduce<T> max(Var<T>, int, bool); \
  template ArgReduce<T> min(Var<T>, int, bool);
UKMD_INSTANTIATE(float)
UKMD_INSTANTIATE(double)
#undef UKMD_INSTANTIATE

}  // namespace ukmd::ad
