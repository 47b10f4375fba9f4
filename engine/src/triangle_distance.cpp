#include "ukmd/engine/triangle_distance.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>  // cross()

namespace ukmd {

// Closest point on segment [a, b] to p (a == b allowed).
Vec3d closest_on_segment(const Vec3d& p, const Vec3d& a, const Vec3d& b) {
  const Vec3d ab = b - a;
  const double len2 = ab.squaredNorm();
  if (!(len2 > 0)) return a;
  const double t = std::clamp((p - a).dot(ab) / len2, 0.0, 1.0);
  return a + t * ab;
}

// Ericson, Real-Time Collision Detection 5.1.5: Voronoi regions of the triangle. The face
// region divides by the squared doubled area, so degenerate triangles use their edges instead.
Vec3d closest_on_triangle(const Vec3d& p, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Vec3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Vec3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0 && d1 - d3 > 0) return a + (d1 / (d1 - d3)) * ab;
  const Vec3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0 && d2 - d6 > 0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0 && (d4 - d3) + (d5 - d6) > 0)
    return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double denom = va + vb + vc;
  if (!(denom > 1e-300) || va < 0 || vb < 0 || vc < 0) {
    // Degenerate (or rounding put us in no region): best of the three edges.
    const std::array<Vec3d, 3> cand{closest_on_segment(p, a, b), closest_on_segment(p, b, c),
                                    closest_on_segment(p, c, a)};
    size_t k = 0;
    for (size_t j = 1; j < 3; ++j)
      if ((cand[j] - p).squaredNorm() < (cand[k] - p).squaredNorm()) k = j;
    return cand[k];
  }
  const double v = vb / denom, w = vc / denom;
  return a + ab * v + ac * w;
}

// Squared distance between segments [p1, q1] and [p2, q2] (Ericson 5.1.9; degenerate ok).
double segment_segment_sq_dist(const Vec3d& p1, const Vec3d& q1, const Vec3d& p2, const Vec3d& q2) {
  const Vec3d d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0, t = 0;
  if (a <= 0 && e <= 0) return r.squaredNorm();
  if (a <= 0) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= 0) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > 0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return ((p1 + d1 * s) - (p2 + d2 * t)).squaredNorm();
}

// Does segment [p, q] cross triangle (a, b, c)? (Moller-Trumbore; parallel segments report
// no crossing, which is safe: the caller's edge-edge and vertex-face distances cover them.)
bool segment_hits_triangle(const Vec3d& p, const Vec3d& q, const Vec3d& a, const Vec3d& b, const Vec3d& c) {
  const Vec3d dir = q - p, e1 = b - a, e2 = c - a, h = dir.cross(e2);
  const double det = e1.dot(h);
  if (std::abs(det) < 1e-300) return false;
  const double inv = 1.0 / det;
  const Vec3d s = p - a;
  const double u = inv * s.dot(h);
  if (u < 0 || u > 1) return false;
  const Vec3d qv = s.cross(e1);
  const double v = inv * dir.dot(qv);
  if (v < 0 || u + v > 1) return false;
  const double t = inv * e2.dot(qv);
  return t >= 0 && t <= 1;
}

// Squared distance between triangles A and B: 0 if they cross, else the least of the six
// vertex-face and nine edge-edge distances (the minimum of two disjoint triangles is always
// attained by one of those pairs).
double triangle_triangle_sq_dist(const std::array<Vec3d, 3>& A, const std::array<Vec3d, 3>& B) {
  for (int i = 0; i < 3; ++i) {
    if (segment_hits_triangle(A[i], A[(i + 1) % 3], B[0], B[1], B[2])) return 0;
    if (segment_hits_triangle(B[i], B[(i + 1) % 3], A[0], A[1], A[2])) return 0;
  }
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    best = std::min(best, (closest_on_triangle(A[i], B[0], B[1], B[2]) - A[i]).squaredNorm());
    best = std::min(best, (closest_on_triangle(B[i], A[0], A[1], A[2]) - B[i]).squaredNorm());
    for (int j = 0; j < 3; ++j)
      best = std::min(best, segment_segment_sq_dist(A[i], A[(i + 1) % 3], B[j], B[(j + 1) % 3]));
  }
  return best;
}

}  // namespace ukmd
