// Exact distances between points, segments and triangles in 3D, in double precision (Ericson,
// Real-Time Collision Detection, 5.1.2, 5.1.5, 5.1.9). The building blocks of the BVH
// closest-point queries and of mesh-to-mesh distances. Degenerate triangles and segments
// (repeated or collinear corners) are handled: they fall back to their edges or endpoints.
#pragma once

#include <array>

#include "ukmd/engine/types.h"

namespace ukmd {

// Closest point to p on segment [a, b] (a == b allowed).
Vec3d closest_on_segment(const Vec3d& p, const Vec3d& a, const Vec3d& b);
// Closest point to p on triangle (a, b, c).
Vec3d closest_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c);
// Squared distance between segments [p1, q1] and [p2, q2].
double segment_segment_sq_dist(const Vec3d& p1, const Vec3d& q1, const Vec3d& p2, const Vec3d& q2);
// Does segment [p, q] cross triangle (a, b, c)?
bool segment_hits_triangle(const Vec3d& p, const Vec3d& q, const Vec3d& a, const Vec3d& b, const Vec3d& c);
// Squared distance between triangles A and B (corners as rows of 3): 0 when they intersect.
double triangle_triangle_sq_dist(const std::array<Vec3d, 3>& A, const std::array<Vec3d, 3>& B);

}  // namespace ukmd
