#include "ukmd/nn/max_pool.h"

#include "kernel_util.h"

#include "ukmd/engine/check.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::nn {
namespace {

// d/dx[b, m, j] max_m x[b, m, j] = 1 at the saved argmax m, else 0.
template <class T>
void max_over_points_backward(ad::Tape<T>& t, const ad::Node<T>& n) {
  const ad::Node<T>& nx = t.input(n, 0);
  if (!nx.grad) return;
  const int64_t b = nx.shape[0], pts = nx.shape[1], c = nx.shape[2];
  const T* g = n.grad;
  T* dx = nx.grad;
  for (int64_t i = 0; i < b; ++i)
    for (int64_t j = 0; j < c; ++j) dx[(i * pts + n.idx[i * c + j]) * c + j] += g[i * c + j];
}

}  // namespace

template <class T>
ad::Var<T> max_over_points(ad::Var<T> x) {
  ad::Tape<T>& t = ad::tape_of<T>("max_over_points", {x});
  const ad::Shape& xs = x.shape();
  UKMD_CHECK(xs.rank == 3 && xs[1] >= 1,
             "[nn] max_over_points: x must be [b, n, c] with n >= 1, got " << xs.str());
  const int64_t b = xs[0], pts = xs[1], c = xs[2];
  const uint32_t id = t.add_node("max_over_points", ad::Shape({b, c}), {x}, &max_over_points_backward<T>);
  ad::Node<T>& n = t.node(id);
  n.idx = t.alloc_index(b * c);
  int32_t* idx = n.idx;
  const T* xv = t.input(n, 0).value;
  T* y = n.value;
  parallel_for(0, b, [&](int64_t i) {
    const T* xi = xv + i * pts * c;
    T* yi = y + i * c;
    int32_t* ii = idx + i * c;
    for (int64_t j = 0; j < c; ++j) yi[j] = xi[j], ii[j] = 0;
    for (int64_t m = 1; m < pts; ++m)  // rows outer, channels inner: vectorises over channels
      for (int64_t j = 0; j < c; ++j) {
        const T v = xi[m * c + j];
        const bool gt = v > yi[j];
        yi[j] = gt ? v : yi[j];
        ii[j] = gt ? static_cast<int32_t>(m) : ii[j];
      }
  }, detail::serial_below(b * pts * c));
  return t.finish(id);
}

template ad::Var<float> max_over_points(ad::Var<float>);
template ad::Var<double> max_over_points(ad::Var<double>);

}  // namespace ukmd::nn
