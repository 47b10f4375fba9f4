#include "ukmd/nn/dense.h"

#include <vector>

#include "kernel_util.h"
#include "ukmd/engine/check.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::nn {
namespace {

using detail::CMapMat;
using detail::CMapRowVec;
using detail::MapMat;

// dx += dy W;  dW += dy^T x;  db += sum_rows dy.
template <class T>
void dense_backward(ad::Tape<T>& t, const ad::Node<T>& n) {
  const ad::Node<T>& nx = t.input(n, 0);
  const ad::Node<T>& nw = t.input(n, 1);
  const ad::Node<T>* nb = n.in_count > 2 ? &t.input(n, 2) : nullptr;
  const int64_t out = nw.shape[0], in = nw.shape[1];
  const int64_t rows = nx.numel() / in;
  const detail::RowBlocks blocks = detail::row_blocks(rows);
  T* dw_part = nw.grad ? t.alloc(blocks.count * out * in) : nullptr;
  T* db_part = (nb && nb->grad) ? t.alloc(blocks.count * out) : nullptr;
  const T* g = n.grad;
  CMapMat<T> W(nw.value, out, in);
  parallel_for(0, blocks.count, [&](int64_t i) {
    const int64_t r0 = blocks.begin(i), len = blocks.end(i) - r0;
    CMapMat<T> G(g + r0 * out, len, out);
    if (nx.grad) {
      MapMat<T> dX(nx.grad + r0 * in, len, in);
      dX.noalias() += G * W;
    }
    if (dw_part) {
      MapMat<T> dW(dw_part + i * out * in, out, in);
      dW.noalias() = G.transpose() * CMapMat<T>(nx.value + r0 * in, len, in);
    }
    if (db_part) {
      T* db = db_part + i * out;
      std::fill_n(db, out, T(0));
      for (int64_t r = 0; r < len; ++r)
        for (int64_t o = 0; o < out; ++o) db[o] += G(r, o);
    }
  }, detail::serial_below(rows * in * out));
  // Combine the block partials in block order; each element has one writer.
  if (dw_part)
    parallel_for(0, out, [&](int64_t o) {
      for (int64_t i = 0; i < blocks.count; ++i)
        for (int64_t k = 0; k < in; ++k) nw.grad[o * in + k] += dw_part[(i * out + o) * in + k];
    }, detail::serial_below(blocks.count * out * in));
  if (db_part)
    for (int64_t i = 0; i < blocks.count; ++i)
      for (int64_t o = 0; o < out; ++o) nb->grad[o] += db_part[i * out + o];
}

template <class T>
ad::Var<T> dense_impl(ad::Var<T> x, ad::Var<T> W, const ad::Var<T>* b) {
  ad::Tape<T>& t = b ? ad::tape_of<T>("dense", {x, W, *b}) : ad::tape_of<T>("dense", {x, W});
  const ad::Shape& xs = x.shape();
  const ad::Shape& ws = W.shape();
  UKMD_CHECK(xs.rank >= 1, "[nn] dense: x must have rank >= 1, got " << xs.str());
  UKMD_CHECK(ws.rank == 2, "[nn] dense: W must be [out, in], got " << ws.str());
  UKMD_CHECK_EQ(xs[-1], ws[1], "[nn] dense: x " << xs.str() << " and W " << ws.str()
                                                << " disagree on the input width");
  if (b)
    UKMD_CHECK(b->shape() == ad::Shape({ws[0]}),
               "[nn] dense: bias must be [" << ws[0] << "], got " << b->shape().str());
  ad::Shape ys = xs;
  ys.dims[ys.rank - 1] = ws[0];
  const uint32_t id = b ? t.add_node("dense", ys, {x, W, *b}, &dense_backward<T>)
                        : t.add_node("dense", ys, {x, W}, &dense_backward<T>);
  const ad::Node<T>& n = t.node(id);
  const int64_t out = ws[0], in = ws[1];
  const int64_t rows = xs.numel() / in;
  const T* xv = t.input(n, 0).value;
  CMapMat<T> Wm(t.input(n, 1).value, out, in);
  const T* bv = b ? t.input(n, 2).value : nullptr;
  T* y = n.value;
  const detail::RowBlocks blocks = detail::row_blocks(rows);
  // Per sub-block GEMMs, the same tiles as the fused layers use (so both round alike).
  parallel_for(0, blocks.count, [&](int64_t i) {
    for (int64_t r0 = blocks.begin(i); r0 < blocks.end(i); r0 += detail::kSubRows) {
      const int64_t len = std::min(blocks.end(i) - r0, detail::kSubRows);
      MapMat<T> Y(y + r0 * out, len, out);
      Y.noalias() = CMapMat<T>(xv + r0 * in, len, in) * Wm.transpose();
      if (bv) Y.rowwise() += CMapRowVec<T>(bv, out);
    }
  }, detail::serial_below(rows * in * out));
  return t.finish(id);
}

}  // namespace

template <class T>
ad::Var<T> dense(ad::Var<T> x, ad::Var<T> W, ad::Var<T> b) {
  return dense_impl(x, W, &b);
}
template <class T>
ad::Var<T> dense(ad::Var<T> x, ad::Var<T> W) {
  return dense_impl<T>(x, W, nullptr);
}

template ad::Var<float> dense(ad::Var<float>, ad::Var<float>, ad::Var<float>);
template ad::Var<double> dense(ad::Var<double>, ad::Var<double>, ad::Var<double>);
template ad::Var<float> dense(ad::Var<float>, ad::Var<float>);
template ad::Var<double> dense(ad::Var<double>, ad::Var<double>);

}  // namespace ukmd::nn
