// Squared bidirectional Chamfer distance as a tape op (pipeline/METHOD.md §0), over the engine
// kernel (engine/chamfer.h): CD(X, Y) = mean_x min_y |x-y|^2 + mean_y min_x |x-y|^2.
// The forward saves only the nearest-neighbour indices (both ways); the backward scatters
//   dX_i += g (2/|X|) (x_i - y_nn(i)),  dY_nn(i) -= same,  and symmetrically for each y.
// Nearest neighbours are piecewise constant, so this is the exact gradient away from ties.
// float runs the SIMD / KD-tree engine kernel (parallel over pairs and points); double runs
// the engine's scalar reference, for gradient checks.
#pragma once

#include "ukmd/autodiff/tape.h"

namespace ukmd::ad {

// X [n,3] and Y [m,3] -> [] ; or X [b,n,3] and Y [b,m,3] -> [b] (one distance per pair).
template <class T>
Var<T> chamfer(Var<T> x, Var<T> y);

}  // namespace ukmd::ad
