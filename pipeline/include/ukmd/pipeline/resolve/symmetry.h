// Rotational symmetry of a part about one of its box axes. A part that is symmetric about an
// axis (a knob, a turntable) can turn about it without changing its geometry, so the motion
// fits see no hinge for it and lock onto an arbitrary one; the symmetry axis is then the only
// hinge the geometry allows. Not in the paper or the released code: resolve gives a part typed
// hinge its symmetry axis, through the box centre, when exactly one axis is symmetric
// (ResolveConfig::symmetric_hinge_axis).
#pragma once

#include "ukmd/engine/types.h"
#include "ukmd/pipeline/resolve/resolve.h"

namespace ukmd::pipeline {

// `P` #P x 3 samples of the part, `box` its oriented box. For each box axis k (through box.c)
// the cloud is turned by 0.7, 1.6 and 2.5 rad; the score is the largest mean distance from the
// turned points to their nearest original point, divided by the mean distance of a point to
// its nearest other point (the sampling spacing). Symmetric about k when the score < tolerance
// and the two other half-extents differ by less than `extent_ratio` (a flat plate turned in
// its plane mostly lands on itself: real doors and lids scored 1.3-2.1, turntables and a
// round knob 1.00-1.10). Returns k (0..2) when exactly one axis is symmetric, else -1 (none,
// or a sphere-like part).
int symmetry_axis(const Points& P, const Box& box, double tolerance = 1.2, double extent_ratio = 0.1);

// The score above for one axis k (1 for a perfectly symmetric, densely sampled cloud).
double symmetry_score(const Points& P, const Box& box, int k);

// n-fold symmetry (ResolveConfig::nfold_symmetric_axis): a spoked handwheel or a fan is
// unchanged by turns of 2 pi / n about its axis but not by others, so symmetry_axis misses it
// and its fits see no hinge either. For each box axis k whose two other half-extents differ by
// less than `extent_ratio`, the cloud is turned by 2 pi / n, n = 3..8, each turn scored as
// above; n-fold symmetric about k when the best turn scores below `tolerance` and the worst at
// least `contrast` times the best. A flat plate turned in its plane scores about the same at
// every n (real doors and lids 1.2-2.0, worst within 1.6x the best), spoked Safe handwheels
// 1.0-1.1 at n = 4 or 8 and 3-7 at n = 5. Returns k when exactly one axis qualifies, else -1.
int nfold_symmetry_axis(const Points& P, const Box& box, double tolerance = 1.3, double contrast = 2.0,
                        double extent_ratio = 0.1);

// Gives `hinge` the symmetry axis k (0..2) of the part's oriented box `box`, through its centre,
// and, when `full_turn` (ResolveConfig::symmetric_full_turn), the range of a free turn,
// [-2pi, 2pi].
void turn_about_symmetry_axis(TypeAnnotation& hinge, const Box& box, int k, bool full_turn);

}  // namespace ukmd::pipeline
