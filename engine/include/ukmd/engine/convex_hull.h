// Convex hulls, the first step of every box fit (pipeline/METHOD.md §2.4).
//   convex_hull_3d: quickhull in double precision with a thick-plane tolerance, returning the
//     hull as outward-oriented triangles over the input's point indices. A point within `eps`
//     of the current hull counts as inside, so coplanar and duplicate points never become
//     vertices; a near-coplanar eye point whose horizon is not a single loop is dropped as
//     inside (it lies within rounding noise of the hull). An eye barely above a near-flat
//     region can lie beyond a horizon edge, over a neighbour it is within eps of; the cone
//     face on that edge would face the interior and swallow the hull, so such a neighbour is
//     replaced too (checked against a point inside the first simplex). Known limit: outside points of a
//     deleted face are re-offered to the new cone faces only (classic quickhull), so on
//     near-coplanar float input a few points can end up outside an old face (box-surface
//     samples: up to 1.5 % of the box's smallest half extent).
//     min_volume_box therefore refits its final box on all points. Flat, collinear or
//     < 4 point input (thickness below eps) gives an empty result: callers treat it as
//     degenerate.
//   convex_hull_2d: Andrew's monotone chain, counter-clockwise, collinear points removed.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "ukmd/engine/types.h"

namespace ukmd {

struct Hull3 {
  std::vector<Eigen::Vector3i> faces;  // outward (counter-clockwise from outside) triangles
  std::vector<int32_t> vertices;       // sorted indices of the input points used by `faces`
  bool empty() const { return faces.empty(); }
};

// Hull of the rows of `X` (#X x 3, any frame). eps < 0 selects the default tolerance,
// 1e-6 x (largest absolute coordinate + largest AABB extent): comfortably above float input
// rounding, so float samples of a plane are reported flat (empty hull).
Hull3 convex_hull_3d(const PointsD& X, double eps = -1);

// Counter-clockwise hull vertices (indices into P, #P x 2) starting at the lowest-x point
// (lowest y among ties). Fewer than 3 results means P is collinear or has < 3 distinct points.
std::vector<int32_t> convex_hull_2d(const Eigen::Matrix<double, Eigen::Dynamic, 2>& P);

}  // namespace ukmd
