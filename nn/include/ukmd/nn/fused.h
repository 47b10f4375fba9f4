// Fused layers: linear -> batch_norm -> leaky_relu as one op with one analytic backward, the
// PointNet layer. The same math as the composition
//   ad::leaky_relu(batch_norm(ad::linear(x, W, b), gamma, beta, mode, running, opt), slope)
// (and, for the _max form, ad::max of it over the points axis, first index on ties), and it
// passes the same gradient check;
// only intermediate buffers and passes over memory are saved. Per row block the GEMM output
// tile is reduced to batch statistics while it is still in cache, and in backward the
// pre-activation gradient tile is fed straight to the two GEMMs (dx = dz W, dW += dz^T x).
//
// Backward, with z = x W^T + b, xh = (z - mean) istd, h = gamma xh + beta, y = lrelu(h):
//   dh = dy lrelu'(h);  dgamma = sum dh xh;  dbeta = sum dh;
//   train: dz = gamma istd (dh - mean(dh) - xh mean(dh xh));  eval: dz = gamma istd dh;
//   dx = dz W;  dW = dz^T x;  db = sum dz   (0 up to rounding in training mode).
// lrelu'(h) is read off y (y > 0 iff h > 0), so slope must be >= 0.
#pragma once

#include <type_traits>

#include "ukmd/autodiff/tape.h"
#include "ukmd/nn/batch_norm.h"

namespace ukmd::nn {

// x [..., in] (rank >= 2), W [out, in], b, gamma, beta [out] -> [..., out].
// Batch statistics are over all leading dimensions together (see batch_norm.h).
// running: as in batch_norm (may be null in training; required in eval); a non-deduced
// parameter so that nullptr can be passed.
template <class T>
ad::Var<T> dense_bn_lrelu(ad::Var<T> x, ad::Var<T> W, ad::Var<T> b, ad::Var<T> gamma, ad::Var<T> beta, Mode mode,
                          std::type_identity_t<BatchNormStats<T>>* running, double slope,
                          const BatchNormOptions& opt = {});

// The same followed by the max over the points axis: x [b, n, in] -> [b, out]. The
// [b, n, out] activation is never formed: the activation is monotone in z per channel, so
// the pooled point is the per-item argmax of z (gamma > 0) or argmin (gamma < 0), tracked
// while z is computed. Backward routes the pooled gradient to that point only. Ties in z go
// to the first index, like ad::max; where rounding makes y tie between different z the
// gradient goes to the extreme z (an equally valid subgradient).
template <class T>
ad::Var<T> dense_bn_lrelu_max(ad::Var<T> x, ad::Var<T> W, ad::Var<T> b, ad::Var<T> gamma, ad::Var<T> beta, Mode mode,
                              std::type_identity_t<BatchNormStats<T>>* running, double slope,
                              const BatchNormOptions& opt = {});

}  // namespace ukmd::nn
