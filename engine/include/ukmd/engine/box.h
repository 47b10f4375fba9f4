// Oriented boxes fitted to point clouds (pipeline/METHOD.md §2.4) and the box queries used around
// them. A Box (types.h) is (R, c, z): R's columns are the axes (world frame), c the centre,
// z the half-extents; local coordinates of x are R^T (x - c).
//   min_volume_box  trimesh.bounds.oriented_bounds: over every hull-face normal, the minimum-
//                   area rectangle of the projection (rotating calipers) times the height;
//                   the least volume wins. Extents ascending, R a proper rotation.
//   y_aligned_box   rotation about world +Y only: minimum-area rectangle of the (x, z)
//                   projection, long horizontal axis first, then +Y, then the short one.
//   pca_box         the fallback for degenerate (flat, collinear, < 4 point) clouds.
// Every fit clamps half-extents to >= kMinHalfExtent (1e-6), as the reference does.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/types.h"

namespace ukmd {

inline constexpr float kMinHalfExtent = 1e-6f;

// Minimum-area enclosing rectangle of a 2-D point set, from its hull edge directions.
struct Rect2 {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  Eigen::Vector2d axis0 = Eigen::Vector2d::UnitX();  // unit; axis1 = (-axis0.y, axis0.x)
  Eigen::Vector2d half = Eigen::Vector2d::Zero();    // half-extents along axis0, axis1
};

// `P` #P x 2 points. Returns false (rect untouched) when P is collinear or has < 3 distinct
// points. Ties between equal-area candidates keep the first hull edge (deterministic).
bool min_area_rect(const Eigen::Matrix<double, Eigen::Dynamic, 2>& P, Rect2& rect);

// `X` #X x 3 points (#X >= 1), world frame. Approximate minimum-volume box of §2.4 / G20
// (`get_bbox`): z ascending, R = [x y x*y] with det +1, box contains every point. Falls back
// to pca_box (then sorted ascending) when the hull is degenerate. Hull normals are tried in
// parallel (parallel_for); the result does not depend on the thread count.
Box min_volume_box(const Points& X);

// `X` #X x 3 points (#X >= 1), world frame. §2.4 `get_yaxis_aligned_bbox`: R's columns are
// (long horizontal axis, +Y, short horizontal axis), det +1 (the reference's frame has -Y in
// the middle, det -1; only |local| coordinates are ever used, so the two are equivalent, G21).
// z = (long/2, y-range/2, short/2); the centre is the rectangle centre in x, z and mid-range
// in y. Falls back to pca_box when the (x, z) projection is collinear or < 3 points.
Box y_aligned_box(const Points& X);

// Principal axes of `X` (#X x 3, #X >= 1): the mean, the eigenvalues of the covariance
// (divided by #X) in ascending order, and their unit eigenvectors as columns.
struct PrincipalAxes {
  Vec3d mean = Vec3d::Zero();
  Vec3d values = Vec3d::Zero();
  Mat3d vectors = Mat3d::Identity();
};
PrincipalAxes principal_axes(const Points& X);

// `X` #X x 3 points (#X >= 1). The reference's PCA fallback: centre = mean (not mid-range,
// for parity, so the box need not contain every point), axes = principal directions sorted by
// ascending half-extent, z = half of the local coordinate ranges, det R = +1.
Box pca_box(const Points& X);

// The column of box.R (0..2) nearest `direction` (any non-zero length), in either sense; the
// first column on ties.
int nearest_box_axis(const Vec3f& direction, const Box& box);

// 6 x 3 face centres c +- z_a R[:, a] in the order -x, +x, -y, +y, -z, +z (box axes).
Eigen::Matrix<float, 6, 3, Eigen::RowMajor> box_face_centers(const Box& box);

// 8 x 3 corners c + R diag(s) z, row k having s_a = (bit a of k) ? +1 : -1.
Eigen::Matrix<float, 8, 3, Eigen::RowMajor> box_corners(const Box& box);

// The box as a closed surface: box_corners and 12 triangles wound outward (for det R = -1 too).
Mesh box_mesh(const Box& box);

// The axis-aligned box [lo, hi] (R = I).
Box aabb_as_box(const Vec3f& lo, const Vec3f& hi);

// True when z_a - |local_a| > -tol on all three axes (§2 step 3 uses tol = 0.001).
bool in_box(const Box& box, const Vec3f& x, float tol = 0.0f);

// `X` #X x 3 points; indices (ascending) of the rows with in_box(box, row, tol).
std::vector<int32_t> points_in_box(const Box& box, const Points& X, float tol = 0.0f);

// Box volume 8 z0 z1 z2.
inline double box_volume(const Box& box) { return 8.0 * double(box.z[0]) * box.z[1] * box.z[2]; }

}  // namespace ukmd
