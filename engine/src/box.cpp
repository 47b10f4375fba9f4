#include "ukmd/engine/box.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "ukmd/engine/check.h"
#include "ukmd/engine/convex_hull.h"
#include "ukmd/engine/parallel.h"

namespace ukmd {
namespace {

using Points2D = Eigen::Matrix<double, Eigen::Dynamic, 2>;

// Box from three orthonormal axes (any order, any handedness) and full extents along them:
// sorted ascending, third axis rebuilt as x cross y so det R = +1, half-extents clamped.
Box make_sorted_box(const std::array<Vec3d, 3>& axes, const Vec3d& extent, const Vec3d& centre) {
  std::array<int, 3> o{0, 1, 2};
  std::stable_sort(o.begin(), o.end(), [&](int a, int b) { return extent[a] < extent[b]; });
  Box box;
  const Vec3d x = axes[o[0]], y = axes[o[1]];
  box.R.col(0) = x.cast<float>();
  box.R.col(1) = y.cast<float>();
  box.R.col(2) = x.cross(y).cast<float>();
  for (int a = 0; a < 3; ++a) box.z[a] = std::max(kMinHalfExtent, static_cast<float>(extent[o[a]] / 2));
  box.c = centre.cast<float>();
  return box;
}

void check_points(const Points& X, const char* who) {
  UKMD_CHECK(X.rows() >= 1, who << " needs at least one point");
  UKMD_CHECK(X.allFinite(), who << " non-finite point coordinate");
}

// An orthonormal basis (e1, e2) of the plane perpendicular to unit d.
void plane_basis(const Vec3d& d, Vec3d& e1, Vec3d& e2) {
  int a = 0;
  d.cwiseAbs().minCoeff(&a);  // the axis least aligned with d
  e1 = d.cross(Vec3d::Unit(a)).normalized();
  e2 = d.cross(e1);
}

struct SlabFit {
  double volume = std::numeric_limits<double>::infinity();
  Rect2 rect;
  double lo = 0, hi = 0;  // extent along the normal
};

// Minimum-area rectangle of the projection of X's rows `rows` (all when empty) onto the plane
// perpendicular to d, and the height along d.
SlabFit fit_slab(const PointsD& X, const std::vector<int32_t>& rows, const Vec3d& d) {
  Vec3d e1, e2;
  plane_basis(d, e1, e2);
  const Eigen::Index n = rows.empty() ? X.rows() : static_cast<Eigen::Index>(rows.size());
  Points2D P(n, 2);
  SlabFit fit;
  fit.lo = std::numeric_limits<double>::infinity();
  fit.hi = -fit.lo;
  for (Eigen::Index k = 0; k < n; ++k) {
    const Vec3d p = X.row(rows.empty() ? k : rows[static_cast<size_t>(k)]).transpose();
    P(k, 0) = p.dot(e1);
    P(k, 1) = p.dot(e2);
    const double h = p.dot(d);
    fit.lo = std::min(fit.lo, h);
    fit.hi = std::max(fit.hi, h);
  }
  if (!min_area_rect(P, fit.rect)) return fit;
  fit.volume = 4 * fit.rect.half[0] * fit.rect.half[1] * (fit.hi - fit.lo);
  return fit;
}

}  // namespace

bool min_area_rect(const Points2D& P, Rect2& rect) {
  const std::vector<int32_t> hull = convex_hull_2d(P);
  const size_t m = hull.size();
  if (m < 3) return false;
  std::vector<Eigen::Vector2d> Q(m);
  for (size_t k = 0; k < m; ++k) Q[k] = P.row(hull[k]).transpose();
  auto dir = [&](size_t i) { return Eigen::Vector2d((Q[(i + 1) % m] - Q[i]).normalized()); };
  auto inward = [](const Eigen::Vector2d& u) { return Eigen::Vector2d(-u.y(), u.x()); };

  // Rotating calipers: for edge i, r/l are the extremes along the edge direction, t the
  // farthest point from the edge. All three only move forward as the edge turns CCW.
  size_t r = 0, t = 0, l = 0;
  {
    const Eigen::Vector2d u = dir(0), nrm = inward(u);
    for (size_t k = 1; k < m; ++k) {
      if (Q[k].dot(u) > Q[r].dot(u)) r = k;
      if (Q[k].dot(nrm) > Q[t].dot(nrm)) t = k;
      if (Q[k].dot(u) < Q[l].dot(u)) l = k;
    }
  }
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < m; ++i) {
    const Eigen::Vector2d u = dir(i), nrm = inward(u);
    for (size_t s = 0; s < m && (Q[(r + 1) % m] - Q[r]).dot(u) > 0; ++s) r = (r + 1) % m;
    for (size_t s = 0; s < m && (Q[(t + 1) % m] - Q[t]).dot(nrm) > 0; ++s) t = (t + 1) % m;
    for (size_t s = 0; s < m && (Q[(l + 1) % m] - Q[l]).dot(u) < 0; ++s) l = (l + 1) % m;
    const double umax = Q[r].dot(u), umin = Q[l].dot(u);
    const double nmin = Q[i].dot(nrm), nmax = Q[t].dot(nrm);
    const double area = (umax - umin) * (nmax - nmin);
    if (area < best) {
      best = area;
      rect.axis0 = u;
      rect.half = Eigen::Vector2d((umax - umin) / 2, (nmax - nmin) / 2);
      rect.centre = u * ((umax + umin) / 2) + nrm * ((nmax + nmin) / 2);
    }
  }
  return true;
}

PrincipalAxes principal_axes(const Points& X) {
  // Fixed-size accumulation (no dynamic GEMM: it is slower for #X x 3 and trips a GCC 12
  // AVX-512 false -Wmaybe-uninitialized inside Eigen).
  PrincipalAxes pa;
  for (Eigen::Index i = 0; i < X.rows(); ++i) pa.mean += X.row(i).cast<double>().transpose();
  pa.mean /= static_cast<double>(X.rows());
  Mat3d cov = Mat3d::Zero();
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Vec3d d = X.row(i).cast<double>().transpose() - pa.mean;
    cov += d * d.transpose();
  }
  cov /= static_cast<double>(X.rows());
  const Eigen::SelfAdjointEigenSolver<Mat3d> eig(cov);
  pa.values = eig.eigenvalues();
  pa.vectors = eig.eigenvectors();
  return pa;
}

Box pca_box(const Points& X) {
  check_points(X, "[pca_box]");
  const PrincipalAxes pa = principal_axes(X);
  const Vec3d& mean = pa.mean;
  const Mat3d& V = pa.vectors;
  Vec3d lo = Vec3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Vec3d l = V.transpose() * (X.row(i).cast<double>().transpose() - mean);
    lo = lo.cwiseMin(l);
    hi = hi.cwiseMax(l);
  }
  const Vec3d extent = hi - lo;
  return make_sorted_box({V.col(0), V.col(1), V.col(2)}, extent, mean);
}

Box min_volume_box(const Points& X) {
  check_points(X, "[min_volume_box]");
  const PointsD XD = X.cast<double>();
  const Hull3 hull = convex_hull_3d(XD);
  if (hull.empty()) return pca_box(X);

  // Unique face normals, rounded to 1e-6 (trimesh rounds to 10 digits, but our float input
  // splits each flat face into near-coplanar triangles whose normals differ by ~1e-7; their
  // slabs are the same to ~1e-6 relative volume) and sign-canonicalised (n, -n: same slab).
  std::vector<std::array<int64_t, 3>> keys;
  keys.reserve(hull.faces.size());
  for (const Eigen::Vector3i& f : hull.faces) {
    const Vec3d a = XD.row(f[0]).transpose(), b = XD.row(f[1]).transpose(), c = XD.row(f[2]).transpose();
    Vec3d n = (b - a).cross(c - a);
    if (!(n.norm() > 0)) continue;
    n.normalize();
    int big = 0;
    n.cwiseAbs().maxCoeff(&big);
    if (n[big] < 0) n = -n;
    keys.push_back({std::llround(n.x() * 1e6), std::llround(n.y() * 1e6), std::llround(n.z() * 1e6)});
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  if (keys.empty()) return pca_box(X);
  auto normal_of = [&](size_t k) {
    return Vec3d(double(keys[k][0]), double(keys[k][1]), double(keys[k][2])).normalized();
  };

  // Per hull face: unit normal and vertices, for the silhouette test below.
  const size_t nf = hull.faces.size();
  std::vector<Vec3d> face_n(nf);
  for (size_t f = 0; f < nf; ++f) {
    const Eigen::Vector3i& t = hull.faces[f];
    const Vec3d a = XD.row(t[0]).transpose(), b = XD.row(t[1]).transpose(), c = XD.row(t[2]).transpose();
    const Vec3d n = (b - a).cross(c - a);
    face_n[f] = n.norm() > 0 ? Vec3d(n.normalized()) : Vec3d::Zero();
  }
  // Volume per normal. Only silhouette vertices can be corners of the projected hull: a vertex
  // whose incident faces all face strictly towards (or away from) d projects inside the
  // shadow. So per normal the 2-D hull runs on the few vertices with incident faces of both
  // signs (zero counting as both), not on every hull vertex. One slot per normal, so the choice
  // (least volume, then lowest key) is the same for any thread count.
  std::vector<double> volume(keys.size());
  parallel_for(
      0, static_cast<int64_t>(keys.size()),
      [&](int64_t k) {
        const Vec3d d = normal_of(static_cast<size_t>(k));
        std::vector<uint8_t> side(static_cast<size_t>(X.rows()), 0);  // bit 0: faces +d, bit 1: -d
        for (size_t f = 0; f < nf; ++f) {
          const double s = face_n[f].dot(d);
          const uint8_t bits = static_cast<uint8_t>((s > -1e-9 ? 1 : 0) | (s < 1e-9 ? 2 : 0));
          for (int j = 0; j < 3; ++j) side[static_cast<size_t>(hull.faces[f][j])] |= bits;
        }
        std::vector<int32_t> rows;
        for (int32_t v : hull.vertices)
          if (side[static_cast<size_t>(v)] == 3) rows.push_back(v);
        // Height over every hull vertex (the silhouette need not hold the extremes along d).
        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        for (int32_t v : hull.vertices) {
          const double h = XD.row(v).dot(d.transpose());
          lo = std::min(lo, h);
          hi = std::max(hi, h);
        }
        SlabFit fit = rows.size() >= 3 ? fit_slab(XD, rows, d) : SlabFit{};
        volume[static_cast<size_t>(k)] = 4 * fit.rect.half[0] * fit.rect.half[1] * (hi - lo);
        if (!std::isfinite(fit.volume)) volume[static_cast<size_t>(k)] = std::numeric_limits<double>::infinity();
      },
      16);
  const size_t best = static_cast<size_t>(std::min_element(volume.begin(), volume.end()) - volume.begin());
  if (!std::isfinite(volume[best])) return pca_box(X);

  // Refit the winning slab over all points so the box certainly contains each of them (the
  // hull drops points within its tolerance).
  const Vec3d d = normal_of(best);
  const SlabFit fit = fit_slab(XD, {}, d);
  if (!std::isfinite(fit.volume)) return pca_box(X);
  Vec3d e1, e2;
  plane_basis(d, e1, e2);
  const Eigen::Vector2d u = fit.rect.axis0, v(-u.y(), u.x());
  const std::array<Vec3d, 3> axes{e1 * u.x() + e2 * u.y(), e1 * v.x() + e2 * v.y(), d};
  const Vec3d extent(2 * fit.rect.half[0], 2 * fit.rect.half[1], fit.hi - fit.lo);
  const Vec3d centre = e1 * fit.rect.centre.x() + e2 * fit.rect.centre.y() + d * ((fit.lo + fit.hi) / 2);
  return make_sorted_box(axes, extent, centre);
}

Box y_aligned_box(const Points& X) {
  check_points(X, "[y_aligned_box]");
  Points2D P(X.rows(), 2);
  P.col(0) = X.col(0).cast<double>();
  P.col(1) = X.col(2).cast<double>();
  Rect2 rect;
  if (!min_area_rect(P, rect)) return pca_box(X);
  Eigen::Vector2d a = rect.axis0, half = rect.half;
  if (half[0] < half[1]) {  // long horizontal axis first
    a = Eigen::Vector2d(-a.y(), a.x());
    std::swap(half[0], half[1]);
  }
  const double ylo = X.col(1).minCoeff(), yhi = X.col(1).maxCoeff();
  Box box;
  const Vec3f x(float(a.x()), 0.0f, float(a.y())), y = Vec3f::UnitY();
  box.R.col(0) = x;
  box.R.col(1) = y;
  box.R.col(2) = x.cross(y);  // (-a.y, 0, a.x): the short horizontal axis
  box.c = Vec3f(float(rect.centre.x()), float((ylo + yhi) / 2), float(rect.centre.y()));
  box.z = Vec3f(float(half[0]), float((yhi - ylo) / 2), float(half[1])).cwiseMax(kMinHalfExtent);
  return box;
}

int nearest_box_axis(const Vec3f& direction, const Box& box) {
  const Vec3f a = direction.normalized();
  int best = 0;
  for (int i = 1; i < 3; ++i)
    if (std::abs(a.dot(box.R.col(i).normalized())) > std::abs(a.dot(box.R.col(best).normalized()))) best = i;
  return best;
}

Eigen::Matrix<float, 6, 3, Eigen::RowMajor> box_face_centers(const Box& box) {
  Eigen::Matrix<float, 6, 3, Eigen::RowMajor> out;
  for (int a = 0; a < 3; ++a) {
    out.row(2 * a) = (box.c - box.z[a] * box.R.col(a)).transpose();
    out.row(2 * a + 1) = (box.c + box.z[a] * box.R.col(a)).transpose();
  }
  return out;
}

Eigen::Matrix<float, 8, 3, Eigen::RowMajor> box_corners(const Box& box) {
  Eigen::Matrix<float, 8, 3, Eigen::RowMajor> out;
  for (int k = 0; k < 8; ++k) {
    Vec3f s;
    for (int a = 0; a < 3; ++a) s[a] = (k >> a & 1) ? box.z[a] : -box.z[a];
    out.row(k) = (box.c + box.R * s).transpose();
  }
  return out;
}

Mesh box_mesh(const Box& box) {
  Mesh m;
  m.V = box_corners(box);
  m.F.resize(12, 3);
  // two triangles per face, counter-clockwise seen from outside for a right-handed R
  m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  if (box.R.determinant() < 0) m.F.col(1).swap(m.F.col(2));
  return m;
}

Box aabb_as_box(const Vec3f& lo, const Vec3f& hi) {
  Box b;
  b.R.setIdentity();
  b.c = 0.5f * (lo + hi);
  b.z = 0.5f * (hi - lo);
  return b;
}

bool in_box(const Box& box, const Vec3f& x, float tol) {
  const Vec3f local = box.R.transpose() * (x - box.c);
  return ((box.z - local.cwiseAbs()).array() > -tol).all();
}

std::vector<int32_t> points_in_box(const Box& box, const Points& X, float tol) {
  std::vector<int32_t> out;
  for (Eigen::Index i = 0; i < X.rows(); ++i)
    if (in_box(box, X.row(i).transpose(), tol)) out.push_back(static_cast<int32_t>(i));
  return out;
}

}  // namespace ukmd
