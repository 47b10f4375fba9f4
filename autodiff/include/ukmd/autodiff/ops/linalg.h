// Linear algebra on the last axes: matrix products (Eigen's GEMM underneath), the PyTorch
// `linear` layer primitive, axis transposition, and the 3-vector ops of geometry (dot, cross,
// norm, normalize), which act on the last axis and broadcast the leading ones NumPy-style.
//
// Backward, with G the output gradient:
//   matmul  C = A B:          dA = G B^T,  dB = A^T G (summed over a broadcast batch)
//   linear  Y = X W^T + b:    dX = G W,    dW = G^T X,  db = sum of G's rows
//   dot     y = a.b:          da = g b,    db = g a
//   cross   c = a x b:        da = b x g,  db = g x a
//   norm    y = |x|:          dx = g x/|x|, defined 0 at x = 0
//   normalize y = x/max(|x|, eps): dx = (g - y (y.g))/|x| when |x| > eps, g/eps otherwise
#pragma once

#include "ukmd/autodiff/tape.h"

namespace ukmd::ad {

// A [m,k] x B [k,n] -> [m,n];  A [b,m,k] x B [b,k,n] -> [b,m,n];  A [b,m,k] x B [k,n] -> [b,m,n].
template <class T>
Var<T> matmul(Var<T> a, Var<T> b);

// x [..,in] (rank 1 to 4), W [out,in], bias [out] -> [..,out];  y = x W^T + bias.
template <class T>
Var<T> linear(Var<T> x, Var<T> w, Var<T> bias);
template <class T>
Var<T> linear(Var<T> x, Var<T> w);  // no bias

// x with dimensions d0 and d1 swapped (negative counts from the back); a copy.
template <class T>
Var<T> transpose(Var<T> x, int d0, int d1);

// a [..,k], b [..,k] (leading dimensions broadcast) -> [..]: sum over the last axis of a*b.
template <class T>
Var<T> dot(Var<T> a, Var<T> b);
// a [..,3], b [..,3] (leading dimensions broadcast) -> [..,3]: the right-handed cross product.
template <class T>
Var<T> cross(Var<T> a, Var<T> b);
// x [..,k] -> [..]: the Euclidean length along the last axis.
template <class T>
Var<T> norm(Var<T> x);
// x [..,k] -> [..,k]: x / max(|x|, eps), as torch.nn.functional.normalize. The guard keeps a
// zero vector at zero (with gradient g/eps) instead of producing NaN.
template <class T>
Var<T> normalize(Var<T> x, double eps = 1e-12);

}  // namespace ukmd::ad
