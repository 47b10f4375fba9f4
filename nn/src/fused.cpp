#include "ukmd/nn/fused.h"

#include <cmath>
#include <vector>

#include "batch_norm_util.h"
#include "kernel_util.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::nn {
namespace {

using detail::CMapMat;
using detail::CMapRowVec;
using detail::kSubRows;
using detail::MapMat;

// Node layout: inputs x, W, b, gamma, beta; saved = [z (rows*out), mean (out), istd (out)]
// (batch statistics in training, running ones in eval); idx = argmax rows (pooled form).
enum : int { kIpMode = 0, kIpPool = 1, kIpPoints = 2 };

template <class T>
void fused_backward(ad::Tape<T>& t, const ad::Node<T>& n) {
  const ad::Node<T>& nx = t.input(n, 0);
  const ad::Node<T>& nw = t.input(n, 1);
  const ad::Node<T>& nb = t.input(n, 2);
  const ad::Node<T>& ng = t.input(n, 3);
  const ad::Node<T>& nbeta = t.input(n, 4);
  const int64_t out = nw.shape[0], in = nw.shape[1];
  const int64_t rows = nx.numel() / in;
  const bool train = n.ip[kIpMode] == static_cast<int64_t>(Mode::kTrain);
  const bool pool = n.ip[kIpPool] != 0;
  const int64_t pts = n.ip[kIpPoints];
  const T slope = static_cast<T>(n.p[0]);
  const T* z = n.saved;
  const T* mean = z + rows * out;
  const T* istd = mean + out;
  const T* g = n.grad;
  const T* y = n.value;
  const detail::RowBlocks blocks = detail::row_blocks(rows);

  // Pass 1: s1 = sum dh, s2 = sum dh xh per channel.
  std::vector<double> s1(out, 0.0), s2(out, 0.0);
  T* dh_pool = nullptr;  // pooled form: dh at the argmax rows, [b, out]
  if (pool) {
    const int64_t items = n.shape[0];
    dh_pool = t.alloc(items * out);
    for (int64_t i = 0; i < items; ++i)
      for (int64_t j = 0; j < out; ++j) {
        const int64_t m = i * pts + n.idx[i * out + j];
        const T xh = (z[m * out + j] - mean[j]) * istd[j];
        const T gg = g[i * out + j];
        const T dh = y[i * out + j] > 0 ? gg : slope * gg;
        dh_pool[i * out + j] = dh;
        s1[j] += dh;
        s2[j] += double(dh) * double(xh);
      }
  } else {
    std::vector<double> part(static_cast<size_t>(2 * blocks.count * out), 0.0);
    std::vector<T> acc(static_cast<size_t>(2 * blocks.count * out));
    parallel_for(0, blocks.count, [&](int64_t i) {
      double* p1 = part.data() + 2 * i * out;
      double* p2 = p1 + out;
      T* a1 = acc.data() + 2 * i * out;
      T* a2 = a1 + out;
      for (int64_t r0 = blocks.begin(i); r0 < blocks.end(i); r0 += kSubRows) {
        const int64_t r1 = std::min(blocks.end(i), r0 + kSubRows);
        std::fill_n(a1, 2 * out, T(0));
        for (int64_t r = r0; r < r1; ++r)
          for (int64_t j = 0; j < out; ++j) {
            const T xh = (z[r * out + j] - mean[j]) * istd[j];
            const T gg = g[r * out + j];
            const T dh = y[r * out + j] > 0 ? gg : slope * gg;
            a1[j] += dh;
            a2[j] += dh * xh;
          }
        for (int64_t j = 0; j < out; ++j) p1[j] += a1[j], p2[j] += a2[j];
      }
    }, detail::serial_below(rows * out));
    for (int64_t i = 0; i < blocks.count; ++i)
      for (int64_t j = 0; j < out; ++j)
        s1[j] += part[2 * i * out + j], s2[j] += part[(2 * i + 1) * out + j];
  }
  if (ng.grad)
    for (int64_t j = 0; j < out; ++j) ng.grad[j] += static_cast<T>(s2[j]);
  if (nbeta.grad)
    for (int64_t j = 0; j < out; ++j) nbeta.grad[j] += static_cast<T>(s1[j]);
  if (!nx.grad && !nw.grad && !nb.grad) return;

  // Pass 2, per sub-block: the dz tile, then dx += dz W and dW_block += dz^T x.
  std::vector<T> k(out), m1(out), m2(out);
  for (int64_t j = 0; j < out; ++j) {
    k[j] = ng.value[j] * istd[j];
    m1[j] = train ? static_cast<T>(s1[j] / double(rows)) : T(0);
    m2[j] = train ? static_cast<T>(s2[j] / double(rows)) : T(0);
  }
  T* tiles = t.alloc(blocks.count * kSubRows * out);
  T* dw_part = nw.grad ? t.alloc(blocks.count * out * in) : nullptr;
  T* db_part = nb.grad ? t.alloc(blocks.count * out) : nullptr;
  CMapMat<T> W(nw.value, out, in);
  parallel_for(0, blocks.count, [&](int64_t i) {
    T* tile = tiles + i * kSubRows * out;
    if (db_part) std::fill_n(db_part + i * out, out, T(0));
    bool first = true;
    for (int64_t r0 = blocks.begin(i); r0 < blocks.end(i); r0 += kSubRows) {
      const int64_t len = std::min(blocks.end(i) - r0, kSubRows);
      if (pool) {
        // dh is zero off the argmax rows; the sparse part is added below.
        for (int64_t r = 0; r < len; ++r) {
          const T* zr = z + (r0 + r) * out;
          T* dz = tile + r * out;
          for (int64_t j = 0; j < out; ++j) dz[j] = -k[j] * (m1[j] + (zr[j] - mean[j]) * istd[j] * m2[j]);
        }
        for (int64_t item = r0 / pts; item <= (r0 + len - 1) / pts; ++item)
          for (int64_t j = 0; j < out; ++j) {
            const int64_t m = item * pts + n.idx[item * out + j];
            if (m >= r0 && m < r0 + len) tile[(m - r0) * out + j] += k[j] * dh_pool[item * out + j];
          }
      } else {
        for (int64_t r = 0; r < len; ++r) {
          const int64_t o = (r0 + r) * out;
          T* dz = tile + r * out;
          for (int64_t j = 0; j < out; ++j) {
            const T xh = (z[o + j] - mean[j]) * istd[j];
            const T gg = g[o + j];
            const T dh = y[o + j] > 0 ? gg : slope * gg;
            dz[j] = k[j] * (dh - m1[j] - xh * m2[j]);
          }
        }
      }
      CMapMat<T> G(tile, len, out);
      if (nx.grad) {
        MapMat<T> dX(nx.grad + r0 * in, len, in);
        dX.noalias() += G * W;
      }
      if (dw_part) {
        MapMat<T> dW(dw_part + i * out * in, out, in);
        CMapMat<T> X(nx.value + r0 * in, len, in);
        if (first)
          dW.noalias() = G.transpose() * X;
        else
          dW.noalias() += G.transpose() * X;
      }
      if (db_part) {
        T* db = db_part + i * out;
        for (int64_t r = 0; r < len; ++r)
          for (int64_t j = 0; j < out; ++j) db[j] += tile[r * out + j];
      }
      first = false;
    }
  }, detail::serial_below(rows * out * in));
  if (dw_part)
    parallel_for(0, out, [&](int64_t o) {
      T* dst = nw.grad + o * in;
      for (int64_t i = 0; i < blocks.count; ++i) {
        const T* src = dw_part + (i * out + o) * in;
        for (int64_t q = 0; q < in; ++q) dst[q] += src[q];
      }
    }, detail::serial_below(blocks.count * out * in));
  if (db_part)
    for (int64_t i = 0; i < blocks.count; ++i)
      for (int64_t j = 0; j < out; ++j) nb.grad[j] += db_part[i * out + j];
}

template <class T>
ad::Var<T> fused_impl(ad::Var<T> x, ad::Var<T> W, ad::Var<T> b, ad::Var<T> gamma,
                      ad::Var<T> beta, Mode mode, std::type_identity_t<BatchNormStats<T>>* running, double slope,
                      const BatchNormOptions& opt, bool pool) {
  const char* op = pool ? "dense_bn_lrelu_max" : "dense_bn_lrelu";
  ad::Tape<T>& t = ad::tape_of<T>(op, {x, W, b, gamma, beta});
  const ad::Shape& xs = x.shape();
  const ad::Shape& ws = W.shape();
  if (pool)
    UKMD_CHECK(xs.rank == 3 && xs[1] >= 1, "[nn] " << op << ": x must be [b, n, in], got " << xs.str());
  else
    UKMD_CHECK(xs.rank >= 2, "[nn] " << op << ": x must be [..., in] with rank >= 2, got " << xs.str());
  UKMD_CHECK(ws.rank == 2, "[nn] " << op << ": W must be [out, in], got " << ws.str());
  UKMD_CHECK_EQ(xs[-1], ws[1], "[nn] " << op << ": x " << xs.str() << " and W " << ws.str()
                                       << " disagree on the input width");
  const int64_t out = ws[0], in = ws[1];
  const int64_t rows = xs.numel() / in;
  UKMD_CHECK(b.shape() == ad::Shape({out}), "[nn] " << op << ": b must be [" << out << "], got " << b.shape().str());
  detail::check_bn_args(op, gamma.shape(), beta.shape(), out, mode, running, rows);
  UKMD_CHECK(slope >= 0, "[nn] " << op << ": slope must be >= 0, got " << slope);

  ad::Shape ys = xs;
  if (pool)
    ys = ad::Shape({xs[0], out});
  else
    ys.dims[ys.rank - 1] = out;
  const uint32_t id = t.add_node(op, ys, {x, W, b, gamma, beta}, &fused_backward<T>);
  ad::Node<T>& n = t.node(id);
  n.ip[kIpMode] = static_cast<int64_t>(mode);
  n.ip[kIpPool] = pool ? 1 : 0;
  n.ip[kIpPoints] = pool ? xs[1] : 0;
  n.p[0] = slope;
  n.p[1] = opt.eps;
  n.saved = t.alloc(rows * out + 2 * out);
  if (pool) n.idx = t.alloc_index(xs[0] * out);
  T* z = n.saved;
  T* mean = z + rows * out;
  T* istd = mean + out;
  const T* xv = t.input(n, 0).value;
  const T* bv = t.input(n, 2).value;
  const T* gv = t.input(n, 3).value;
  const T* betav = t.input(n, 4).value;
  CMapMat<T> Wm(t.input(n, 1).value, out, in);
  const detail::RowBlocks blocks = detail::row_blocks(rows);

  // Pass 1: z = x W^T + b per sub-block, reduced to batch statistics while cache-hot.
  const bool train = mode == Mode::kTrain;
  detail::BlockStats st(train ? blocks.count : 0, out);
  std::vector<T> scratch(train ? static_cast<size_t>(3 * out * blocks.count) : 0);
  parallel_for(0, blocks.count, [&](int64_t i) {
    for (int64_t r0 = blocks.begin(i); r0 < blocks.end(i); r0 += kSubRows) {
      const int64_t len = std::min(blocks.end(i) - r0, kSubRows);
      MapMat<T> Z(z + r0 * out, len, out);
      Z.noalias() = CMapMat<T>(xv + r0 * in, len, in) * Wm.transpose();
      Z.rowwise() += CMapRowVec<T>(bv, out);
      if (train)
        detail::accumulate_stats(z + r0 * out, len, out, st.n[i], st.mean_of(i), st.m2_of(i),
                                 scratch.data() + 3 * out * i);
    }
  }, detail::serial_below(rows * out * in));
  if (train) {
    st.finish(opt.eps, opt.momentum, running, mean, istd);
  } else {
    for (int64_t j = 0; j < out; ++j) {
      mean[j] = running->mean[j];
      istd[j] = static_cast<T>(1.0 / std::sqrt(double(running->var[j]) + opt.eps));
    }
  }

  // Pass 2: y = lrelu(gamma (z - mean) istd + beta), written out or max-pooled per item.
  // Same expression as batch_norm followed by leaky_relu, so the two agree to the bit.
  const T sl = static_cast<T>(slope);
  T* y = n.value;
  if (!pool) {
    parallel_for(0, blocks.count, [&](int64_t i) {
      for (int64_t r = blocks.begin(i); r < blocks.end(i); ++r)
        for (int64_t j = 0; j < out; ++j) {
          const T h = gv[j] * ((z[r * out + j] - mean[j]) * istd[j]) + betav[j];
          y[r * out + j] = h > 0 ? h : sl * h;
        }
    }, detail::serial_below(rows * out));
  } else {
    const int64_t pts = xs[1];
    int32_t* idx = n.idx;
    parallel_for(0, xs[0], [&](int64_t i) {
      T* yi = y + i * out;
      int32_t* ii = idx + i * out;
      for (int64_t m = 0; m < pts; ++m) {
        const T* zr = z + (i * pts + m) * out;
        for (int64_t j = 0; j < out; ++j) {
          const T h = gv[j] * ((zr[j] - mean[j]) * istd[j]) + betav[j];
          const T v = h > 0 ? h : sl * h;
          const bool gt = m == 0 || v > yi[j];  // first index wins ties
          yi[j] = gt ? v : yi[j];
          ii[j] = gt ? static_cast<int32_t>(m) : ii[j];
        }
      }
    }, detail::serial_below(rows * out));
  }
  return t.finish(id);
}

}  // namespace

template <class T>
ad::Var<T> dense_bn_lrelu(ad::Var<T> x, ad::Var<T> W, ad::Var<T> b, ad::Var<T> gamma,
                          ad::Var<T> beta, Mode mode,
                          std::type_identity_t<BatchNormStats<T>>* running, double slope,
                          const BatchNormOptions& opt) {
  return fused_impl(x, W, b, gamma, beta, mode, running, slope, opt, false);
}

template <class T>
ad::Var<T> dense_bn_lrelu_max(ad::Var<T> x, ad::Var<T> W, ad::Var<T> b, ad::Var<T> gamma,
                              ad::Var<T> beta, Mode mode,
                              std::type_identity_t<BatchNormStats<T>>* running, double slope,
                              const BatchNormOptions& opt) {
  return fused_impl(x, W, b, gamma, beta, mode, running, slope, opt, true);
}

#define UKMD_INSTANTIATE(T)                                                                     \
  template ad::Var<T> dense_bn_lrelu<T>(ad::Var<T>, ad::Var<T>, ad::Var<T>, ad::Var<T>,         \
                                        ad::Var<T>, Mode, BatchNormStats<T>*, double,           \
                                        const BatchNormOptions&);                               \
  template ad::Var<T> dense_bn_lrelu_max<T>(ad::Var<T>, ad::Var<T>, ad::Var<T>, ad::Var<T>,     \
                                            ad::Var<T>, Mode, BatchNormStats<T>*, double,       \
                                            const BatchNormOptions&);
UKMD_INSTANTIATE(float)
UKMD_INSTANTIATE(double)
#undef UKMD_INSTANTIATE

}  // namespace ukmd::nn
