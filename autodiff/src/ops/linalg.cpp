// GCC 12 reports -Wmaybe-uninitialized inside its own AVX-512 intrinsics when Eigen's GEMM
// packs panels (the _mm512_undefined_* pass-through operands, GCC bug 105593); it must be
// silenced before immintrin.h is first read, as in engine/src/chamfer.cpp.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "ukmd/autodiff/ops/linalg.h"

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "axis_util.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::ad {
namespace {

using detail::for_each_strided;
using detail::for_rows;
using detail::leading;
using detail::row_broadcast;
using detail::RowBroadcast;
using detail::shape_error;
using detail::StridedView;

constexpr int64_t kParallelMin = 1 << 15;  // elements (or flops) below which we stay serial

template <class T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class T>
using CMap = Eigen::Map<const Mat<T>>;
template <class T>
using MMap = Eigen::Map<Mat<T>>;
template <class T>
using CVec = Eigen::Map<const Eigen::Matrix<T, 1, Eigen::Dynamic>>;
template <class T>
using MVec = Eigen::Map<Eigen::Matrix<T, 1, Eigen::Dynamic>>;

// f(batch) over batches: in parallel when there are several batches and enough work (each
// batch's GEMM then runs single-threaded), otherwise serially with Eigen free to thread.
template <class F>
void for_batches(int64_t batches, int64_t flops_per_batch, F&& f) {
  if (batches > 1 && batches * flops_per_batch >= kParallelMin) parallel_for(0, batches, f);
  else
    for (int64_t i = 0; i < batches; ++i) f(i);
}

// ---- matmul: C = A B per batch; ip = batches, m, k, n. A is [batches*m, k] when B has no
// batch (the broadcast case flattens A's batch into rows). dA = G B^T, dB = A^T G ----
template <class T>
void matmul_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& na = t.input(n, 0);
  const Node<T>& nb = t.input(n, 1);
  const int64_t batches = n.ip[0], m = n.ip[1], k = n.ip[2], nn = n.ip[3];
  for_batches(batches, m * k * nn, [&](int64_t i) {
    CMap<T> g(n.grad + i * m * nn, m, nn);
    if (na.grad) MMap<T>(na.grad + i * m * k, m, k).noalias() += g * CMap<T>(nb.value + i * k * nn, k, nn).transpose();
    if (nb.grad) MMap<T>(nb.grad + i * k * nn, k, nn).noalias() += CMap<T>(na.value + i * m * k, m, k).transpose() * g;
  });
}

template <class T>
Var<T> matmul_impl(Var<T> a, Var<T> b) {
  const char* op = "matmul";
  Tape<T>& t = tape_of<T>(op, {a, b});
  const Shape sa = a.shape(), sb = b.shape();
  auto fail = [&](const char* why) { shape_error(op, "shapes " + sa.str() + " and " + sb.str() + " " + why); };
  if (sa.rank < 2 || sa.rank > 3 || sb.rank < 2 || sb.rank > 3 || (sa.rank == 2 && sb.rank == 3))
    fail("are not [m,k]x[k,n], [b,m,k]x[b,k,n] or [b,m,k]x[k,n]");
  if (sa[-1] != sb[-2]) fail("have different inner dimensions");
  if (sa.rank == 3 && sb.rank == 3 && sa[0] != sb[0]) fail("have different batch sizes");
  Shape out = sa;
  out.dims[out.rank - 1] = sb[-1];
  const bool batched = sb.rank == 3;
  const int64_t batches = batched ? sa[0] : 1;
  // Rows of A per batch; without a batch in B, A's batch is flattened into rows.
  const int64_t rows = batched ? sa[1] : (sa.rank == 3 ? sa[0] * sa[1] : sa[0]);
  const int64_t k = sa[-1], nn = sb[-1];
  const uint32_t id = t.add_node(op, out, {a, b}, &matmul_backward<T>);
  Node<T>& n = t.node(id);
  n.ip[0] = batches, n.ip[1] = rows, n.ip[2] = k, n.ip[3] = nn;
  const T* av = t.input(n, 0).value;
  const T* bv = t.input(n, 1).value;
  T* c = n.value;
  for_batches(batches, rows * k * nn, [&](int64_t i) {
    MMap<T>(c + i * rows * nn, rows, nn).noalias() =
        CMap<T>(av + i * rows * k, rows, k) * CMap<T>(bv + i * k * nn, k, nn);
  });
  return t.finish(id);
}

// ---- linear: Y = X W^T + b over X [N, in]; ip = N, in, out, has_bias.
// dX = G W, dW = G^T X, db = column sums of G ----
template <class T>
void linear_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& nx = t.input(n, 0);
  const Node<T>& nw = t.input(n, 1);
  const int64_t rows = n.ip[0], in = n.ip[1], out = n.ip[2];
  CMap<T> g(n.grad, rows, out);
  if (nx.grad) MMap<T>(nx.grad, rows, in).noalias() += g * CMap<T>(nw.value, out, in);
  if (nw.grad) MMap<T>(nw.grad, out, in).noalias() += g.transpose() * CMap<T>(nx.value, rows, in);
  if (n.ip[3]) {
    const Node<T>& nb = t.input(n, 2);
    if (nb.grad) MVec<T>(nb.grad, out) += g.colwise().sum();
  }
}

template <class T>
Var<T> linear_impl(Var<T> x, Var<T> w, const Var<T>* bias) {
  const char* op = "linear";
  Tape<T>& t = bias ? tape_of<T>(op, {x, w, *bias}) : tape_of<T>(op, {x, w});
  const Shape sx = x.shape(), sw = w.shape();
  if (sx.rank < 1 || sw.rank != 2 || sx[-1] != sw[1])
    shape_error(op, "input " + sx.str() + " and weight " + sw.str() + " are not [..,in] and [out,in]");
  if (bias && !(bias->shape() == Shape{sw[0]}))
    shape_error(op, "bias " + bias->shape().str() + " does not match weight " + sw.str());
  const int64_t in = sw[1], out = sw[0];
  const int64_t rows = leading(sx, 1).numel();
  Shape ys = sx;
  ys.dims[ys.rank - 1] = out;
  const std::array<Var<T>, 3> ins = {x, w, bias ? *bias : w};
  const uint32_t id = t.add_node(op, ys, std::span<const Var<T>>(ins.data(), bias ? 3 : 2), &linear_backward<T>);
  Node<T>& n = t.node(id);
  n.ip[0] = rows, n.ip[1] = in, n.ip[2] = out, n.ip[3] = bias ? 1 : 0;
  MMap<T> y(n.value, rows, out);
  y.noalias() = CMap<T>(t.input(n, 0).value, rows, in) * CMap<T>(t.input(n, 1).value, out, in).transpose();
  if (bias) y.rowwise() += CVec<T>(t.input(n, 2).value, out);
  return t.finish(id);
}

// ---- transpose: a permuted copy. Dimensions are padded in front to rank 4; ip[0], ip[1] are
// the swapped padded axes. y[i] = x[src(i)], so dx[src(i)] += g[i] (one-to-one) ----
inline StridedView make_perm(const Shape& in, int p0, int p1) {
  int64_t id[4], ist[4];
  const int pad = 4 - in.rank;
  for (int k = 0; k < 4; ++k) id[k] = k < pad ? 1 : in.dims[k - pad];
  int64_t s = 1;
  for (int k = 3; k >= 0; --k) ist[k] = s, s *= id[k];
  StridedView p{};
  for (int k = 0; k < 4; ++k) {
    const int src = k == p0 ? p1 : (k == p1 ? p0 : k);
    p.od[k] = id[src];
    p.st[k] = ist[src];
  }
  return p;
}

template <class T>
void transpose_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const StridedView p = make_perm(in.shape, static_cast<int>(n.ip[0]), static_cast<int>(n.ip[1]));
  const T* g = n.grad;
  T* gx = in.grad;
  for_each_strided(p, [&](int64_t i, int64_t src) { gx[src] += g[i]; });
}

template <class T>
Var<T> transpose_impl(Var<T> x, int d0, int d1) {
  const char* op = "transpose";
  Tape<T>& t = tape_of<T>(op, {x});
  const Shape s = x.shape();
  const int a0 = detail::normalize_axis(op, s, d0), a1 = detail::normalize_axis(op, s, d1);
  Shape out = s;
  std::swap(out.dims[a0], out.dims[a1]);
  const uint32_t id = t.add_node(op, out, {x}, &transpose_backward<T>);
  Node<T>& n = t.node(id);
  const int pad = 4 - s.rank;
  n.ip[0] = a0 + pad, n.ip[1] = a1 + pad;
  const StridedView p = make_perm(s, a0 + pad, a1 + pad);
  const T* xv = t.input(n, 0).value;
  T* y = n.value;
  for_each_strided(p, [&](int64_t i, int64_t src) { y[i] = xv[src]; });
  return t.finish(id);
}

// ---- ops over the last axis with broadcast leading dimensions ----
template <class T>
RowBroadcast last_axis_broadcast(const char* op, const Shape& sa, const Shape& sb, int64_t need_k) {
  if (sa.rank < 1 || sb.rank < 1 || sa[-1] != sb[-1] || (need_k > 0 && sa[-1] != need_k))
    shape_error(op, "shapes " + sa.str() + " and " + sb.str() + " do not share a last axis" +
                        (need_k > 0 ? " of size " + std::to_string(need_k) : std::string()));
  return row_broadcast(op, leading(sa, 1), leading(sb, 1), sa, sb);
}

// dot: y[r] = sum_j a[ra,j] b[rb,j];  da = g b, db = g a
template <class T>
void dot_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& na = t.input(n, 0);
  const Node<T>& nb = t.input(n, 1);
  const RowBroadcast m = last_axis_broadcast<T>("dot", na.shape, nb.shape, 0);
  const int64_t k = na.shape[-1];
  const T *a = na.value, *b = nb.value, *g = n.grad;
  T *ga = na.grad, *gb = nb.grad;
  const bool exclusive = (!ga || m.a_full) && (!gb || m.b_full);
  for_rows(m, exclusive, k, [&](int64_t r, int64_t ra, int64_t rb) {
    const T* ar = a + ra * k;
    const T* br = b + rb * k;
    if (ga)
      for (int64_t j = 0; j < k; ++j) ga[ra * k + j] += g[r] * br[j];
    if (gb)
      for (int64_t j = 0; j < k; ++j) gb[rb * k + j] += g[r] * ar[j];
  });
}

template <class T>
Var<T> dot_impl(Var<T> a, Var<T> b) {
  Tape<T>& t = tape_of<T>("dot", {a, b});
  const RowBroadcast m = last_axis_broadcast<T>("dot", a.shape(), b.shape(), 0);
  const int64_t k = a.shape()[-1];
  const uint32_t id = t.add_node("dot", m.out, {a, b}, &dot_backward<T>);
  Node<T>& n = t.node(id);
  const T* av = t.input(n, 0).value;
  const T* bv = t.input(n, 1).value;
  T* y = n.value;
  for_rows(m, true, k, [&](int64_t r, int64_t ra, int64_t rb) {
    T s = 0;
    for (int64_t j = 0; j < k; ++j) s += av[ra * k + j] * bv[rb * k + j];
    y[r] = s;
  });
  return t.finish(id);
}

template <class T>
inline void cross3(const T* a, const T* b, T* c) {
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}

// cross: c = a x b;  da = b x g, db = g x a
template <class T>
void cross_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& na = t.input(n, 0);
  const Node<T>& nb = t.input(n, 1);
  const RowBroadcast m = last_axis_broadcast<T>("cross", na.shape, nb.shape, 3);
  const T *a = na.value, *b = nb.value, *g = n.grad;
  T *ga = na.grad, *gb = nb.grad;
  const bool exclusive = (!ga || m.a_full) && (!gb || m.b_full);
  for_rows(m, exclusive, 3, [&](int64_t r, int64_t ra, int64_t rb) {
    T tmp[3];
    if (ga) {
      cross3(b + rb * 3, g + r * 3, tmp);
      for (int j = 0; j < 3; ++j) ga[ra * 3 + j] += tmp[j];
    }
    if (gb) {
      cross3(g + r * 3, a + ra * 3, tmp);
      for (int j = 0; j < 3; ++j) gb[rb * 3 + j] += tmp[j];
    }
  });
}

template <class T>
Var<T> cross_impl(Var<T> a, Var<T> b) {
  Tape<T>& t = tape_of<T>("cross", {a, b});
  const RowBroadcast m = last_axis_broadcast<T>("cross", a.shape(), b.shape(), 3);
  const uint32_t id = t.add_node("cross", detail::with_tail("cross", m.out, {3}), {a, b}, &cross_backward<T>);
  Node<T>& n = t.node(id);
  const T* av = t.input(n, 0).value;
  const T* bv = t.input(n, 1).value;
  T* y = n.value;
  for_rows(m, true, 3, [&](int64_t r, int64_t ra, int64_t rb) { cross3(av + ra * 3, bv + rb * 3, y + r * 3); });
  return t.finish(id);
}

// norm: y = |x|;  dx = g x / y (0 where y = 0)
template <class T>
void norm_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const int64_t k = in.shape[-1], rows = n.numel();
  const T *x = in.value, *y = n.value, *g = n.grad;
  T* gx = in.grad;
  parallel_for(
      0, rows,
      [&](int64_t r) {
        if (y[r] == T(0)) return;
        const T s = g[r] / y[r];
        for (int64_t j = 0; j < k; ++j) gx[r * k + j] += s * x[r * k + j];
      },
      std::max<int64_t>(1, kParallelMin / std::max<int64_t>(1, k)));
}

template <class T>
Var<T> norm_impl(Var<T> x) {
  Tape<T>& t = tape_of<T>("norm", {x});
  if (x.shape().rank < 1) shape_error("norm", "shape " + x.shape().str() + " has no last axis");
  const int64_t k = x.shape()[-1];
  const uint32_t id = t.add_node("norm", leading(x.shape(), 1), {x}, &norm_backward<T>);
  Node<T>& n = t.node(id);
  const T* xv = t.input(n, 0).value;
  T* y = n.value;
  parallel_for(
      0, n.numel(),
      [&](int64_t r) {
        T s = 0;
        for (int64_t j = 0; j < k; ++j) s += xv[r * k + j] * xv[r * k + j];
        y[r] = std::sqrt(s);
      },
      std::max<int64_t>(1, kParallelMin / std::max<int64_t>(1, k)));
  return t.finish(id);
}

// normalize: y = x / max(|x|, eps), |x| saved per row.
//   |x| > eps: dx = (g - y (y.g)) / |x|;  otherwise the divisor is the constant eps: dx = g / eps
template <class T>
void normalize_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const int64_t k = in.shape[-1], rows = n.ip[0];
  const T eps = T(n.p[0]);
  const T *y = n.value, *len = n.saved, *g = n.grad;
  T* gx = in.grad;
  parallel_for(
      0, rows,
      [&](int64_t r) {
        const T* yr = y + r * k;
        const T* gr = g + r * k;
        if (len[r] > eps) {
          T yg = 0;
          for (int64_t j = 0; j < k; ++j) yg += yr[j] * gr[j];
          for (int64_t j = 0; j < k; ++j) gx[r * k + j] += (gr[j] - yr[j] * yg) / len[r];
        } else {
          for (int64_t j = 0; j < k; ++j) gx[r * k + j] += gr[j] / eps;
        }
      },
      std::max<int64_t>(1, kParallelMin / std::max<int64_t>(1, k)));
}

template <class T>
Var<T> normalize_impl(Var<T> x, double eps) {
  Tape<T>& t = tape_of<T>("normalize", {x});
  if (x.shape().rank < 1) shape_error("normalize", "shape " + x.shape().str() + " has no last axis");
  const int64_t k = x.shape()[-1];
  const int64_t rows = leading(x.shape(), 1).numel();
  const uint32_t id = t.add_node("normalize", x.shape(), {x}, &normalize_backward<T>);
  Node<T>& n = t.node(id);
  n.p[0] = eps;
  n.ip[0] = rows;
  n.saved = t.alloc(rows);
  const T* xv = t.input(n, 0).value;
  T* y = n.value;
  T* len = n.saved;
  const T e = T(eps);
  parallel_for(
      0, rows,
      [&](int64_t r) {
        T s = 0;
        for (int64_t j = 0; j < k; ++j) s += xv[r * k + j] * xv[r * k + j];
        len[r] = std::sqrt(s);
        const T inv = T(1) / std::max(len[r], e);
        for (int64_t j = 0; j < k; ++j) y[r * k + j] = xv[r * k + j] * inv;
      },
      std::max<int64_t>(1, kParallelMin / std::max<int64_t>(1, k)));
  return t.finish(id);
}

}  // namespace

template <class T>
Var<T> matmul(Var<T> a, Var<T> b) {
  return matmul_impl(a, b);
}
template <class T>
Var<T> linear(Var<T> x, Var<T> w, Var<T> bias) {
  return linear_impl(x, w, &bias);
}
template <class T>
Var<T> linear(Var<T> x, Var<T> w) {
  return linear_impl<T>(x, w, nullptr);
}
template <class T>
Var<T> transpose(Var<T> x, int d0, int d1) {
  return transpose_impl(x, d0, d1);
}
template <class T>
Var<T> dot(Var<T> a, Var<T> b) {
  return dot_impl(a, b);
}
template <class T>
Var<T> cross(Var<T> a, Var<T> b) {
  return cross_impl(a, b);
}
template <class T>
Var<T> norm(Var<T> x) {
  return norm_impl(x);
}
template <class T>
Var<T> normalize(Var<T> x, double eps) {
  return normalize_impl(x, eps);
}

#define UKMD_INSTANTIATE(T)                       \
  template Var<T> matmul(Var<T>, Var<T>);         \
  template Var<T> linear(Var<T>, Var<T>, Var<T>); \
  template Var<T> linear(Var<T>, Var<T>);         \
  template Var<T> transpose(Var<T>, int, int);    \
  template Var<T> dot(Var<T>, Var<T>);            \
  template Var<T> cross(Var<T>, Var<T>);          \
  template Var<T> norm(Var<T>);                   \
  template Var<T> normalize(Var<T>, double);
UKMD_INSTANTIATE(float)
UKMD_INSTANTIATE(double)
#undef UKMD_INSTANTIATE

}  // namespace ukmd::ad
