// Rotations: the parametrisations a part's motion is optimised in, and applying them to point
// clouds. Matrices are right-handed and act on column vectors (x' = R x); point clouds are
// rows, so rotating a cloud is P R^T. +Y is world up.
//
//   axis_angle_to_matrix  Rodrigues: R = cos(t) I + sin(t) [u]x + (1 - cos(t)) u u^T, u = a/|a|
//   rot_y                 R_y(t) = [[cos t, 0, sin t], [0, 1, 0], [-sin t, 0, cos t]]
//   quat_to_matrix        the unit quaternion q/|q| = (w, x, y, z) as a matrix
//   matrix_to_quat        its inverse on rotations (Shepperd's branches, w >= 0)
//   rot6d_to_matrix       two 3-vectors, Gram-Schmidt (composed of other ops, not fused)
//   matrix_to_axis_angle  the rotation vector (composed: matrix_to_quat, atan2, normalize)
//   rotate_points         P R^T
//   transform_points      (P - pivot) R^T + pivot + t: the hinge x -> R (x - c) + c, then a shift
//
// All but rot6d_to_matrix are fused (one node, forward beside a hand-written backward), since they run over
// 1024-point clouds thousands of times per optimisation. Leading dimensions of the
// parameters broadcast NumPy-style (an axis [3] with angles [b] gives [b,3,3]; a single angle
// is a scalar of shape [], and shape [1] is a batch of one, giving [1,3,3]).
// A zero axis or zero quaternion is guarded (divided by max(|.|, 1e-12)) rather than NaN; it
// does not give a rotation.
#pragma once

#include <stdexcept>
#include <string>

#include "ukmd/autodiff/ops/elementwise.h"
#include "ukmd/autodiff/ops/linalg.h"
#include "ukmd/autodiff/ops/shape_ops.h"
#include "ukmd/autodiff/tape.h"

namespace ukmd::ad {

// axis [..,3] (any nonzero length; normalised inside, differentiably), angle [..] in radians
// -> [..,3,3]. The leading shapes of axis and angle broadcast.
template <class T>
Var<T> axis_angle_to_matrix(Var<T> axis, Var<T> angle);

// angle [..] -> [..,3,3]: rotation about +Y by `angle` radians (right-handed: +Z turns to +X).
template <class T>
Var<T> rot_y(Var<T> angle);

// q [..,4] in (w, x, y, z) order, any nonzero length (normalised inside) -> [..,3,3].
template <class T>
Var<T> quat_to_matrix(Var<T> q);

// R [..,3,3] (a rotation) -> [..,4] (w, x, y, z) with w >= 0, quat_to_matrix's inverse. The
// branch follows the largest of tr R, R00, R11, R22 (smooth within a branch; the gradient is
// that of the branch taken), so it also runs, unnormalised, on matrices near a rotation.
template <class T>
Var<T> matrix_to_quat(Var<T> r);

// x [..,6] -> [..,3,3]: the continuous 6D rotation parametrisation (two 3-vectors a1, a2,
// Gram-Schmidt: b1 = a1/|a1|, b2 = the unit part of a2 orthogonal to b1, b3 = b1 x b2; R's
// columns are b1, b2, b3). Composed of normalize, dot, cross and shape ops, whose gradients it
// takes; a1 and a2 must not be parallel.
template <class T>
Var<T> rot6d_to_matrix(Var<T> x) {
  if (x.shape().rank < 1 || x.shape().rank >= Shape::kMaxRank || x.shape()[-1] != 6)
    throw std::invalid_argument("rot6d_to_matrix: input " + x.shape().str() + " is not [..,6] of rank 1 to " +
                                std::to_string(Shape::kMaxRank - 1));
  const Shape lead1 = [&] {
    Shape s = x.shape();
    s.dims[static_cast<size_t>(s.rank - 1)] = 1;
    return s;
  }();
  Var<T> b1 = normalize(slice(x, -1, 0, 3));
  Var<T> a2 = slice(x, -1, 3, 6);
  Var<T> b2 = normalize(a2 - reshape(dot(b1, a2), lead1) * b1);
  Var<T> rows = concat({b1, b2, cross(b1, b2)}, -1);  // [..,9]: R^T row by row
  Shape out = x.shape();
  out.dims[static_cast<size_t>(out.rank - 1)] = 3;
  out.dims[static_cast<size_t>(out.rank)] = 3;
  out.rank += 1;
  return transpose(reshape(rows, out), -2, -1);
}

// R [..,3,3] (a rotation) -> [..,3]: the rotation vector, unit axis times the angle in
// [0, pi], from matrix_to_quat (angle = 2 atan2(|v|, w), axis = v/|v|). Composed of
// gradient-checked ops; at the identity the axis is undefined (its gradient there is not).
template <class T>
Var<T> matrix_to_axis_angle(Var<T> r) {
  Var<T> q = matrix_to_quat(r);
  Var<T> v = slice(q, -1, 1, 4);
  Shape lead1 = v.shape();
  lead1.dims[static_cast<size_t>(lead1.rank - 1)] = 1;
  Var<T> angle = atan2(reshape(norm(v), lead1), slice(q, -1, 0, 1)) * 2.0;
  return normalize(v) * angle;
}

// P [n,3] or [b,n,3], R [3,3] or [b,3,3] -> [n,3] or [b,n,3]: each row p becomes R p.
// An unbatched R or P is shared by every batch. Points first, as in transform_points.
template <class T>
Var<T> rotate_points(Var<T> p, Var<T> r);

// P [n,3] or [b,n,3], R [3,3] or [b,3,3], t [3] or [b,3], pivot [3] or [b,3]
// -> [n,3] or [b,n,3]: each row p becomes R (p - pivot) + pivot + t.
template <class T>
Var<T> transform_points(Var<T> p, Var<T> r, Var<T> t, Var<T> pivot);

}  // namespace ukmd::ad
