#include "ukmd/nn/fused.h"

#include <cmath>
#include <limits>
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
// (batch statistics in training, running ones in eval); idx = the argmax point of each
// pooled value, [b, out] (pooled form).
enum : int { kIpMode = 0, kIpPool = 1, kIpPoints = 2 };

// Outer blocks and their cache tiles. Plain form: detail::row_blocks. Pooled form: blocks of
// whole items (at most kMaxBlocks), and tiles never cross an item, so a tile's rows belong
// to one item and each item's running maximum has one writer. Both depend on the sizes
// only, never on the thread count.
struct Tiling {
  int64_t rows = 0, per = 0, count = 0;
  int64_t item_rows = 0;  // pooled: points per item; 0: plain
  int64_t begin(int64_t i) const { return std::min(rows, i * per); }
  int64_t end(int64_t i) const { return std::min(rows, (i + 1) * per); }
  // f(r0, len) for the tiles of block i, in row order.
  template <class F>
  void tiles(int64_t i, F&& f) const {
    const int64_t seg = item_rows ? item_rows : per;
    for (int64_t s = begin(i); s < end(i); s += seg) {
      const int64_t se = std::min(end(i), s + seg);
      for (int64_t r = s; r < se; r += kSubRows) f(r, std::min(kSubRows, se - r));
    }
  }
};

Tiling make_tiling(int64_t rows, bool pool, int64_t pts) {
  Tiling t;
  t.rows = rows;
  if (!pool) {
    const detail::RowBlocks b = detail::row_blocks(rows);
    t.per = b.per, t.count = b.count;
    return t;
  }
  const int64_t items = rows / pts;
  const int64_t per_items = (items + detail::kMaxBlocks - 1) / detail::kMaxBlocks;
  t.item_rows = pts;
  t.per = per_items * pts;
  t.count = (items + per_items - 1) / per_items;
  return t;
}

// ---- Elementwise kernels over a [len, c] tile, rows outer and channels inner, as free
// functions on restrict pointers so that the channel loop vectorises (through lambda
// captures the compiler must assume aliasing and stays scalar). ----

// y = lrelu(gamma (z - mean) istd + beta): the expression batch_norm then leaky_relu uses.
template <class T>
void bn_lrelu_rows(const T* __restrict z, T* __restrict y, int64_t len, int64_t c, const T* __restrict gamma,
                   const T* __restrict mean, const T* __restrict istd, const T* __restrict beta, T slope) {
  for (int64_t r = 0; r < len; ++r) {
    const T* __restrict zr = z + r * c;
    T* __restrict yr = y + r * c;
#pragma omp simd
    for (int64_t j = 0; j < c; ++j) {
      const T h = gamma[j] * ((zr[j] - mean[j]) * istd[j]) + beta[j];
      yr[j] = h > 0 ? h : slope * h;
    }
  }
}

// a1 += sum_r dh, a2 += sum_r dh xh with dh = g lrelu'(y), xh = (z - mean) istd.
template <class T>
void dh_sums_rows(const T* __restrict z, const T* __restrict y, const T* __restrict g, int64_t len, int64_t c,
                  const T* __restrict mean, const T* __restrict istd, T slope, T* __restrict a1, T* __restrict a2) {
  for (int64_t r = 0; r < len; ++r) {
    const T* __restrict zr = z + r * c;
    const T* __restrict yr = y + r * c;
    const T* __restrict gr = g + r * c;
#pragma omp simd
    for (int64_t j = 0; j < c; ++j) {
      const T xh = (zr[j] - mean[j]) * istd[j];
      const T dh = yr[j] > 0 ? gr[j] : slope * gr[j];
      a1[j] += dh;
      a2[j] += dh * xh;
    }
  }
}

// dz = k (dh - m1 - xh m2), dh = g lrelu'(y).
template <class T>
void dz_rows(const T* __restrict z, const T* __restrict y, const T* __restrict g, T* __restrict dz, int64_t len,
             int64_t c, const T* __restrict mean, const T* __restrict istd, const T* __restrict k,
             const T* __restrict m1, const T* __restrict m2, T slope) {
  for (int64_t r = 0; r < len; ++r) {
    const T* __restrict zr = z + r * c;
    const T* __restrict yr = y + r * c;
    const T* __restrict gr = g + r * c;
    T* __restrict dr = dz + r * c;
#pragma omp simd
    for (int64_t j = 0; j < c; ++j) {
      const T xh = (zr[j] - mean[j]) * istd[j];
      const T dh = yr[j] > 0 ? gr[j] : slope * gr[j];
      dr[j] = k[j] * (dh - m1[j] - xh * m2[j]);
    }
  }
}

// Pooled form, off the argmax rows (dh = 0): dz = -k (m1 + xh m2).
template <class T>
void dz_rows_pooled(const T* __restrict z, T* __restrict dz, int64_t len, int64_t c, const T* __restrict mean,
                    const T* __restrict istd, const T* __restrict k, const T* __restrict m1, const T* __restrict m2) {
  for (int64_t r = 0; r < len; ++r) {
    const T* __restrict zr = z + r * c;
    T* __restrict dr = dz + r * c;
#pragma omp simd
    for (int64_t j = 0; j < c; ++j) dr[j] = -k[j] * (m1[j] + (zr[j] - mean[j]) * istd[j] * m2[j]);
  }
}

// Running max and min over the rows of a tile, with the first index (m0 + r) on ties.
template <class T>
void extremes_rows(const T* __restrict z, int64_t len, int64_t c, int32_t m0, T* __restrict mx, int32_t* __restrict ix,
                   T* __restrict mn, int32_t* __restrict in) {
  for (int64_t r = 0; r < len; ++r) {
    const T* __restrict zr = z + r * c;
    const int32_t m = m0 + static_cast<int32_t>(r);
#pragma omp simd
    for (int64_t j = 0; j < c; ++j) {
      const bool gt = zr[j] > mx[j], lt = zr[j] < mn[j];
      mx[j] = gt ? zr[j] : mx[j];
      ix[j] = gt ? m : ix[j];
      mn[j] = lt ? zr[j] : mn[j];
      in[j] = lt ? m : in[j];
    }
  }
}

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
  const Tiling tiling = make_tiling(rows, pool, pts);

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
    std::vector<double> part(static_cast<size_t>(2 * tiling.count * out), 0.0);
    std::vector<T> acc(static_cast<size_t>(2 * tiling.count * out));
    detail::for_blocks(tiling.count, rows * out, [&](int64_t i, int) {
      double* p1 = part.data() + 2 * i * out;
      double* p2 = p1 + out;
      T* a1 = acc.data() + 2 * i * out;
      T* a2 = a1 + out;
      tiling.tiles(i, [&](int64_t r0, int64_t len) {
        std::fill_n(a1, 2 * out, T(0));
        dh_sums_rows(z + r0 * out, y + r0 * out, g + r0 * out, len, out, mean, istd, slope, a1, a2);
        for (int64_t j = 0; j < out; ++j) p1[j] += a1[j], p2[j] += a2[j];
      });
    });
    for (int64_t i = 0; i < tiling.count; ++i)
      for (int64_t j = 0; j < out; ++j) s1[j] += part[2 * i * out + j], s2[j] += part[(2 * i + 1) * out + j];
  }
  if (ng.grad)
    for (int64_t j = 0; j < out; ++j) ng.grad[j] += static_cast<T>(s2[j]);
  if (nbeta.grad)
    for (int64_t j = 0; j < out; ++j) nbeta.grad[j] += static_cast<T>(s1[j]);
  if (!nx.grad && !nw.grad && !nb.grad) return;

  // Pass 2, per tile: dz = k (dh - m1 - xh m2) with k = gamma istd (m1 = m2 = 0 in eval),
  // then dx += dz W and dW_block += dz^T x while the tile is in cache.
  std::vector<T> k(out), m1(out), m2(out);
  for (int64_t j = 0; j < out; ++j) {
    k[j] = ng.value[j] * istd[j];
    m1[j] = train ? static_cast<T>(s1[j] / double(rows)) : T(0);
    m2[j] = train ? static_cast<T>(s2[j] / double(rows)) : T(0);
  }
  const int64_t work2 = rows * out * in;
  T* tiles = t.alloc(detail::block_workers(tiling.count, work2) * kSubRows * out);  // per worker
  T* dw_part = nw.grad ? t.alloc(tiling.count * out * in) : nullptr;
  T* db_part = nb.grad ? t.alloc(tiling.count * out) : nullptr;
  CMapMat<T> W(nw.value, out, in);
  detail::for_blocks(tiling.count, work2, [&](int64_t i, int worker) {
    T* tile = tiles + worker * kSubRows * out;
    if (db_part) std::fill_n(db_part + i * out, out, T(0));
    bool first = true;
    tiling.tiles(i, [&](int64_t r0, int64_t len) {
      if (pool) {
        // dh is zero off the argmax rows; the tile lies in one item, whose argmax rows get
        // their k dh below.
        dz_rows_pooled(z + r0 * out, tile, len, out, mean, istd, k.data(), m1.data(), m2.data());
        const int64_t item = r0 / pts, m0 = r0 - item * pts;
        for (int64_t j = 0; j < out; ++j) {
          const int64_t m = n.idx[item * out + j] - m0;
          if (m >= 0 && m < len) tile[m * out + j] += k[j] * dh_pool[item * out + j];
        }
      } else {
        dz_rows(z + r0 * out, y + r0 * out, g + r0 * out, tile, len, out, mean, istd, k.data(), m1.data(), m2.data(),
                slope);
      }
      CMapMat<T> G(tile, len, out);
      if (nx.grad) {
        MapMat<T> dX(nx.grad + r0 * in, len, in);
        dX.noalias() += G * W;
      }
      if (dw_part) {
        MapMat<T> dW(dw_part + i * out * in, out, in);
        CMapMat<T> X(nx.value + r0 * in, len, in);
        if (first) dW.noalias() = G.transpose() * X;
        else dW.noalias() += G.transpose() * X;
      }
      if (db_part) {
        T* db = db_part + i * out;
        for (int64_t r = 0; r < len; ++r)
          for (int64_t j = 0; j < out; ++j) db[j] += tile[r * out + j];
      }
      first = false;
    });
  });
  // Combine the block partials in block order (each element has one writer).
  if (dw_part)
    parallel_for(
        0, out,
        [&](int64_t o) {
          T* dst = nw.grad + o * in;
          for (int64_t i = 0; i < tiling.count; ++i) {
            const T* src = dw_part + (i * out + o) * in;
            for (int64_t q = 0; q < in; ++q) dst[q] += src[q];
          }
        },
        detail::serial_below(tiling.count * out * in));
  if (db_part)
    for (int64_t i = 0; i < tiling.count; ++i)
      for (int64_t j = 0; j < out; ++j) nb.grad[j] += db_part[i * out + j];
}

template <class T>
ad::Var<T> fused_impl(ad::Var<T> x, ad::Var<T> W, ad::Var<T> b, ad::Var<T> gamma, ad::Var<T> beta, Mode mode,
                      BatchNormStats<T>* running, double slope, const BatchNormOptions& opt, bool pool) {
  const char* op = pool ? "dense_bn_lrelu_max" : "dense_bn_lrelu";
  ad::Tape<T>& t = ad::tape_of<T>(op, {x, W, b, gamma, beta});
  const ad::Shape& xs = x.shape();
  const ad::Shape& ws = W.shape();
  if (pool) UKMD_CHECK(xs.rank == 3 && xs[1] >= 1, "[nn] " << op << ": x must be [b, n, in], got " << xs.str());
  else UKMD_CHECK(xs.rank >= 2, "[nn] " << op << ": x must be [..., in] with rank >= 2, got " << xs.str());
  UKMD_CHECK(ws.rank == 2, "[nn] " << op << ": W must be [out, in], got " << ws.str());
  UKMD_CHECK_EQ(xs[-1], ws[1],
                "[nn] " << op << ": x " << xs.str() << " and W " << ws.str() << " disagree on the input width");
  const int64_t out = ws[0], in = ws[1];
  const int64_t rows = xs.numel() / in;
  UKMD_CHECK(b.shape() == ad::Shape({out}), "[nn] " << op << ": b must be [" << out << "], got " << b.shape().str());
  detail::check_bn_args(op, gamma.shape(), beta.shape(), out, mode, running, rows);
  UKMD_CHECK(slope >= 0, "[nn] " << op << ": slope must be >= 0, got " << slope);

  ad::Shape ys = xs;
  if (pool) ys = ad::Shape({xs[0], out});
  else ys.dims[ys.rank - 1] = out;
  const uint32_t id = t.add_node(op, ys, {x, W, b, gamma, beta}, &fused_backward<T>);
  ad::Node<T>& n = t.node(id);
  const int64_t pts = pool ? xs[1] : 0;
  n.ip[kIpMode] = static_cast<int64_t>(mode);
  n.ip[kIpPool] = pool ? 1 : 0;
  n.ip[kIpPoints] = pts;
  n.p[0] = slope;
  n.p[1] = opt.eps;
  n.saved = t.alloc(rows * out + 2 * out);
  T* z = n.saved;
  T* mean = z + rows * out;
  T* istd = mean + out;
  const T* xv = t.input(n, 0).value;
  const T* bv = t.input(n, 2).value;
  const T* gv = t.input(n, 3).value;
  const T* betav = t.input(n, 4).value;
  CMapMat<T> Wm(t.input(n, 1).value, out, in);
  const Tiling tiling = make_tiling(rows, pool, pts);

  // Pooled form: the running max and min of z per item and channel, with their first
  // index. y = lrelu(gamma (z - mean) istd + beta) is monotone in z (every rounded step is),
  // increasing for gamma > 0 and decreasing for gamma < 0, so the max of y over the points is
  // y at the argmax (gamma > 0) or argmin (gamma < 0) of z: the [b, n, out] activation is
  // never formed. (Where rounding makes y tie between different z, the gradient goes to the
  // extreme z rather than the first tied index: an equally valid subgradient.)
  const int64_t items = pool ? xs[0] : 0;
  std::vector<T> zmax(items * out, -std::numeric_limits<T>::infinity());
  std::vector<T> zmin(items * out, std::numeric_limits<T>::infinity());
  std::vector<int32_t> imax(items * out, 0), imin(items * out, 0);

  // Pass 1: z = x W^T + b per tile, reduced to batch statistics (and the per-item extremes)
  // while cache-hot.
  const bool train = mode == Mode::kTrain;
  detail::BlockStats st(train ? tiling.count : 0, out);
  std::vector<T> scratch(train ? static_cast<size_t>(3 * out * tiling.count) : 0);
  detail::for_blocks(tiling.count, rows * out * in, [&](int64_t i, int) {
    tiling.tiles(i, [&](int64_t r0, int64_t len) {
      // Bias first, then accumulate: saves Eigen's zero fill and a second pass for the bias.
      MapMat<T> Z(z + r0 * out, len, out);
      Z.rowwise() = CMapRowVec<T>(bv, out);
      Z.noalias() += CMapMat<T>(xv + r0 * in, len, in) * Wm.transpose();
      if (train)
        detail::accumulate_stats(z + r0 * out, len, out, st.n[i], st.mean_of(i), st.m2_of(i),
                                 scratch.data() + 3 * out * i);
      if (pool) {
        const int64_t item = r0 / pts;
        extremes_rows(z + r0 * out, len, out, static_cast<int32_t>(r0 - item * pts), zmax.data() + item * out,
                      imax.data() + item * out, zmin.data() + item * out, imin.data() + item * out);
      }
    });
  });
  if (train) {
    st.finish(opt.eps, opt.momentum, running, mean, istd);
  } else {
    for (int64_t j = 0; j < out; ++j) {
      mean[j] = running->mean[j];
      istd[j] = static_cast<T>(1.0 / std::sqrt(double(running->var[j]) + opt.eps));
    }
  }

  // Pass 2: y = lrelu(gamma (z - mean) istd + beta), the expression batch_norm followed by
  // leaky_relu evaluates; written out, or evaluated at the pooled point only.
  const T sl = static_cast<T>(slope);
  T* y = n.value;
  if (!pool) {
    detail::for_blocks(tiling.count, rows * out, [&](int64_t i, int) {
      const int64_t r0 = tiling.begin(i);
      bn_lrelu_rows(z + r0 * out, y + r0 * out, tiling.end(i) - r0, out, gv, mean, istd, betav, sl);
    });
  } else {
    n.idx = t.alloc_index(items * out);
    for (int64_t i = 0; i < items; ++i)
      for (int64_t j = 0; j < out; ++j) {
        const T a = gv[j] * istd[j];
        // gamma == 0: y is constant over the points and the first index wins, as in max.
        const int32_t m = a > 0 ? imax[i * out + j] : (a < 0 ? imin[i * out + j] : 0);
        const T h = gv[j] * ((z[(i * pts + m) * out + j] - mean[j]) * istd[j]) + betav[j];
        y[i * out + j] = h > 0 ? h : sl * h;
        n.idx[i * out + j] = m;
      }
  }
  return t.finish(id);
}

}  // namespace

template <class T>
ad::Var<T> dense_bn_lrelu(ad::Var<T> x, ad::Var<T> W, ad::Var<T> b, ad::Var<T> gamma, ad::Var<T> beta, Mode mode,
                          std::type_identity_t<BatchNormStats<T>>* running, double slope, const BatchNormOptions& opt) {
  return fused_impl(x, W, b, gamma, beta, mode, running, slope, opt, false);
}

template <class T>
ad::Var<T> dense_bn_lrelu_max(ad::Var<T> x, ad::Var<T> W, ad::Var<T> b, ad::Var<T> gamma, ad::Var<T> beta, Mode mode,
                              std::type_identity_t<BatchNormStats<T>>* running, double slope,
                              const BatchNormOptions& opt) {
  return fused_impl(x, W, b, gamma, beta, mode, running, slope, opt, true);
}

#define UKMD_INSTANTIATE(T)                                                                                   \
  template ad::Var<T> dense_bn_lrelu<T>(ad::Var<T>, ad::Var<T>, ad::Var<T>, ad::Var<T>, ad::Var<T>, Mode,     \
                                        BatchNormStats<T>*, double, const BatchNormOptions&);                 \
  template ad::Var<T> dense_bn_lrelu_max<T>(ad::Var<T>, ad::Var<T>, ad::Var<T>, ad::Var<T>, ad::Var<T>, Mode, \
                                            BatchNormStats<T>*, double, const BatchNormOptions&);
UKMD_INSTANTIATE(float)
UKMD_INSTANTIATE(double)
#undef UKMD_INSTANTIATE

}  // namespace ukmd::nn
