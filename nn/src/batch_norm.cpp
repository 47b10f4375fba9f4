#include "ukmd/nn/batch_norm.h"

#include <cmath>

#include "batch_norm_util.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::nn {
namespace {

// saved = [mean (c), istd (c)], the statistics used to normalise (batch or running).
// Train, with xh = (x - mean) istd and means over the rows:
//   dx = gamma istd (g - mean(g) - xh mean(g xh)),  dgamma = sum g xh,  dbeta = sum g.
// Eval: the statistics are constants, dx = gamma istd g.
template <class T>
void batch_norm_backward(ad::Tape<T>& t, const ad::Node<T>& n) {
  const ad::Node<T>& nx = t.input(n, 0);
  const ad::Node<T>& ng = t.input(n, 1);
  const ad::Node<T>& nb = t.input(n, 2);
  const int64_t c = n.shape[-1], rows = n.numel() / c;
  const bool train = n.ip[0] == static_cast<int64_t>(Mode::kTrain);
  const T* mean = n.saved;
  const T* istd = n.saved + c;
  const T* x = nx.value;
  const T* g = n.grad;
  const T* gamma = ng.value;
  const detail::RowBlocks blocks = detail::row_blocks(rows);
  // Per-block sums of g and g*xh in double, combined in block order.
  std::vector<double> part(static_cast<size_t>(2 * blocks.count * c), 0.0);
  parallel_for(
      0, blocks.count,
      [&](int64_t i) {
        double* s1 = part.data() + 2 * i * c;
        double* s2 = s1 + c;
        for (int64_t r = blocks.begin(i); r < blocks.end(i); ++r)
          for (int64_t j = 0; j < c; ++j) {
            const double xh = double(x[r * c + j] - mean[j]) * double(istd[j]);
            s1[j] += g[r * c + j];
            s2[j] += g[r * c + j] * xh;
          }
      },
      detail::serial_below(rows * c));
  std::vector<double> s1(c, 0.0), s2(c, 0.0);
  for (int64_t i = 0; i < blocks.count; ++i)
    for (int64_t j = 0; j < c; ++j) s1[j] += part[2 * i * c + j], s2[j] += part[(2 * i + 1) * c + j];
  if (ng.grad)
    for (int64_t j = 0; j < c; ++j) ng.grad[j] += static_cast<T>(s2[j]);
  if (nb.grad)
    for (int64_t j = 0; j < c; ++j) nb.grad[j] += static_cast<T>(s1[j]);
  if (!nx.grad) return;
  std::vector<T> k(c), m1(c), m2(c);
  for (int64_t j = 0; j < c; ++j) {
    k[j] = gamma[j] * istd[j];
    m1[j] = train ? static_cast<T>(s1[j] / double(rows)) : T(0);
    m2[j] = train ? static_cast<T>(s2[j] / double(rows)) : T(0);
  }
  T* dx = nx.grad;
  parallel_for(
      0, blocks.count,
      [&](int64_t i) {
        for (int64_t r = blocks.begin(i); r < blocks.end(i); ++r)
          for (int64_t j = 0; j < c; ++j) {
            const T xh = (x[r * c + j] - mean[j]) * istd[j];
            dx[r * c + j] += k[j] * (g[r * c + j] - m1[j] - xh * m2[j]);
          }
      },
      detail::serial_below(rows * c));
}

}  // namespace

template <class T>
ad::Var<T> batch_norm(ad::Var<T> x, ad::Var<T> gamma, ad::Var<T> beta, Mode mode,
                      std::type_identity_t<BatchNormStats<T>>* running, const BatchNormOptions& opt) {
  ad::Tape<T>& t = ad::tape_of<T>("batch_norm", {x, gamma, beta});
  const ad::Shape& xs = x.shape();
  UKMD_CHECK(xs.rank >= 2, "[nn] batch_norm: x must be [..., c] with rank >= 2, got " << xs.str());
  const int64_t c = xs[-1], rows = xs.numel() / c;
  detail::check_bn_args("batch_norm", gamma.shape(), beta.shape(), c, mode, running, rows);
  const uint32_t id = t.add_node("batch_norm", xs, {x, gamma, beta}, &batch_norm_backward<T>);
  ad::Node<T>& n = t.node(id);
  n.ip[0] = static_cast<int64_t>(mode);
  n.p[0] = opt.eps;
  n.saved = t.alloc(2 * c);
  T* mean = n.saved;
  T* istd = n.saved + c;
  const T* xv = t.input(n, 0).value;
  const T* gv = t.input(n, 1).value;
  const T* bv = t.input(n, 2).value;
  const detail::RowBlocks blocks = detail::row_blocks(rows);
  if (mode == Mode::kTrain) {
    detail::BlockStats st(blocks.count, c);
    std::vector<T> scratch(static_cast<size_t>(3 * c * blocks.count));
    parallel_for(
        0, blocks.count,
        [&](int64_t i) {
          for (int64_t r = blocks.begin(i); r < blocks.end(i); r += detail::kSubRows)
            detail::accumulate_stats(xv + r * c, std::min(detail::kSubRows, blocks.end(i) - r), c, st.n[i],
                                     st.mean_of(i), st.m2_of(i), scratch.data() + 3 * c * i);
        },
        detail::serial_below(rows * c));
    st.finish(opt.eps, opt.momentum, running, mean, istd);
  } else {
    for (int64_t j = 0; j < c; ++j) {
      mean[j] = running->mean[j];
      istd[j] = static_cast<T>(1.0 / std::sqrt(double(running->var[j]) + opt.eps));
    }
  }
  T* y = n.value;
  parallel_for(
      0, blocks.count,
      [&](int64_t i) {
        for (int64_t r = blocks.begin(i); r < blocks.end(i); ++r)
          for (int64_t j = 0; j < c; ++j) y[r * c + j] = gv[j] * ((xv[r * c + j] - mean[j]) * istd[j]) + bv[j];
      },
      detail::serial_below(rows * c));
  return t.finish(id);
}

template ad::Var<float> batch_norm<float>(ad::Var<float>, ad::Var<float>, ad::Var<float>, Mode, BatchNormStats<float>*,
                                          const BatchNormOptions&);
template ad::Var<double> batch_norm<double>(ad::Var<double>, ad::Var<double>, ad::Var<double>, Mode,
                                            BatchNormStats<double>*, const BatchNormOptions&);

}  // namespace ukmd::nn
