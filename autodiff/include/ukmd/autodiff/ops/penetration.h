// The swept-box loss terms of pipeline/METHOD.md §4.5-4.7 as tape ops, over the engine kernels
// (engine/penetration.h), each one fused node with the engine's analytic backward:
//   swept_collision    Col = (1/10) mean_t sum_x pen(x; box moved by t)^2      (L_col inside)
//   swept_box_detach   (1/10) mean_t mean of the 50 smallest out^2(x; moved box) (slider L_det)
//   swept_contact_detach (1/10) mean_t relu(sum of the 10 smallest NN distances - 0.1)
//                                                                                 (hinge L_det)
// The motion is a hinge (axis through pivot, angle = amount) or a slider (axis, distance =
// amount; pivot ignored, its gradient 0). The box frame R is data; its centre and extents are
// inputs. Forward saves nothing but the option scalars; backward re-runs the fused kernel
// with the upstream gradient (cheaper than storing per-point state).
#pragma once

#include "ukmd/autodiff/tape.h"
#include "ukmd/engine/penetration.h"

namespace ukmd::ad {

// points [n,3], axis [3], pivot [3], amount [], centre [3], extents [3] -> [].
// R: the rest box frame (columns = axes). opt: fractions, divisor, threshold, k.
template <class T>
Var<T> swept_collision(Var<T> points, Var<T> axis, Var<T> pivot, Var<T> amount, Var<T> centre, Var<T> extents,
                       const Mat3T<T>& R, MotionType type, const SweepOptions<T>& opt = {});
template <class T>
Var<T> swept_box_detach(Var<T> points, Var<T> axis, Var<T> pivot, Var<T> amount, Var<T> centre, Var<T> extents,
                        const Mat3T<T>& R, MotionType type, const SweepOptions<T>& opt = {});
// cm [n,3] moving contact points, cb [m,3] base contact points, hinge axis [3], pivot [3],
// angle [] -> [].
template <class T>
Var<T> swept_contact_detach(Var<T> cm, Var<T> cb, Var<T> axis, Var<T> pivot, Var<T> angle,
                            const SweepOptions<T>& opt = {});

}  // namespace ukmd::ad
