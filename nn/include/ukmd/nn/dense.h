// dense: the affine map over the last dimension, y[..., o] = sum_i x[..., i] W[o, i] + b[o].
// It is both nn.Linear on [b, c] and the kernel-1 Conv1d on point features: ukmd keeps point
// features channels-last, [b, n, c] (PyTorch's Conv1d sees [b, c, n]), so a pointwise
// convolution is this same op on rows of length c. W keeps PyTorch's [out, in] layout, so
// weights can be copied from a PyTorch state_dict as they are.
//
// Forward and backward are Eigen GEMMs over fixed row blocks (see nn/src/kernel_util.h), with
// the weight and bias gradients summed per block and combined in block order: results do not
// depend on the thread count.
#pragma once

#include "ukmd/autodiff/tape.h"

namespace ukmd::nn {

// x [..., in] (rank >= 1), W [out, in], b [out] -> [..., out].
template <class T>
ad::Var<T> dense(ad::Var<T> x, ad::Var<T> W, ad::Var<T> b);
// Without bias: x [..., in], W [out, in] -> [..., out].
template <class T>
ad::Var<T> dense(ad::Var<T> x, ad::Var<T> W);

}  // namespace ukmd::nn
