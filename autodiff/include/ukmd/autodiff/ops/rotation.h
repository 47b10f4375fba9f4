// Rotations: the parametrisations a part's motion is optimised in, and applying them to point
// clouds. Matrices are right-handed and act on column vectors (x' = R x); point clouds are
// rows, so rotating a cloud is P R^T. +Y is world up.
//
//   axis_angle_to_matrix  Rodrigues: R = cos(t) I + sin(t) [u]x + (1 - cos(t)) u u^T, u = a/|a|
//   rot_y                 R_y(t) = [[cos t, 0, sin t], [0, 1, 0], [-sin t, 0, cos t]]
//   quat_to_matrix        the unit quaternion q/|q| = (w, x, y, z) as a matrix
//   matrix_to_quat        its inverse on rotations (Shepperd's branches, w >= 0)
//   rotate_points         P R^T
//   transform_points      (P - pivot) R^T + pivot + t: the hinge x -> R (x - c) + c, then a shift
//
// All are fused (one node, forward beside a hand-written backward), since they run over
// 1024-point clouds thousands of times per optimisation. Leading dimensions of the
// parameters broadcast NumPy-style (an axis [3] with angles [b] gives [b,3,3]).
// A zero axis or zero quaternion is guarded (divided by max(|.|, 1e-12)) rather than NaN; it
// does not give a rotation.
#pragma once

#include "ukmd/autodiff/tape.h"

namespace ukmd::ad {

// axis [..,3] (any nonzero length; normalised inside, differentiably), angle [..] in radians
// -> [..,3,3]. The leading shapes of axis and angle broadcast.
template <class T> Var<T> axis_angle_to_matrix(Var<T> axis, Var<T> angle);

// angle [..] -> [..,3,3]: rotation about +Y by `angle` radians (right-handed: +Z turns to +X).
template <class T> Var<T> rot_y(Var<T> angle);

// q [..,4] in (w, x, y, z) order, any nonzero length (normalised inside) -> [..,3,3].
template <class T> Var<T> quat_to_matrix(Var<T> q);

// R [..,3,3] (a rotation) -> [..,4] (w, x, y, z) with w >= 0, quat_to_matrix's inverse. The
// branch follows the largest of tr R, R00, R11, R22 (smooth within a branch; the gradient is
// that of the branch taken), so it also runs, unnormalised, on matrices near a rotation.
template <class T> Var<T> matrix_to_quat(Var<T> r);

// R [3,3] or [b,3,3], P [n,3] or [b,n,3] -> [n,3] or [b,n,3]: each row p becomes R p.
// An unbatched R or P is shared by every batch.
template <class T> Var<T> rotate_points(Var<T> r, Var<T> p);

// P [n,3] or [b,n,3], R [3,3] or [b,3,3], t [3] or [b,3], pivot [3] or [b,3]
// -> [n,3] or [b,n,3]: each row p becomes R (p - pivot) + pivot + t.
template <class T> Var<T> transform_points(Var<T> p, Var<T> r, Var<T> t, Var<T> pivot);

}  // namespace ukmd::ad
