// Synthetic articulated joints for the motion tests and benchmarks: a cabinet-like base box
// and a door (hinge) or drawer (slider) moving part, sampled on box surfaces with a seeded
// Rng. Targets are the source articulated by known values, then moved as a whole by a small
// rotation about +Y and a translation, and mildly scaled; every cloud is sampled afresh, so
// the Chamfer cannot reach 0.
// Well-posedness: the cabinet's footprint is a rectangle (0.5 x 0.36) with a plinth in one
// corner, so pre-alignment about +Y has one answer (a square footprint leaves four nearly
// equal ones, and at 128 points sampling noise picks a wrong quarter turn); the drawer runs
// in an opening of the front face, as a real cabinet's does (a closed front face lies inside
// the drawer's box, so sliding out would count as collision).
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "ukmd/engine/rng.h"
#include "ukmd/pipeline/motion/motion_joint.h"

namespace ukmd::test {

// `n` points on the surface of the axis-aligned box centre c, half-extents h (area-weighted).
inline Points box_surface(const Vec3f& c, const Vec3f& h, int n, Rng& rng) {
  const float area[3] = {h[1] * h[2], h[0] * h[2], h[0] * h[1]};  // faces normal to x, y, z
  const float tot = area[0] + area[1] + area[2];
  Points P(n, 3);
  for (int i = 0; i < n; ++i) {
    const float r = float(rng.uniform()) * tot;
    const int ax = r < area[0] ? 0 : (r < area[0] + area[1] ? 1 : 2);
    Vec3f p;
    for (int a = 0; a < 3; ++a) p[a] = float(rng.uniform(-1, 1)) * h[a];
    p[ax] = (rng.uniform() < 0.5 ? -1.0f : 1.0f) * h[ax];
    P.row(i) = (c + p).transpose();
  }
  return P;
}

// `n` points on a wheel (a short cylinder about the z axis through c, radius r, half-width w).
inline Points wheel_surface(const Vec3f& c, float r, float w, int n, Rng& rng) {
  Points P(n, 3);
  for (int i = 0; i < n; ++i) {
    const float t = float(rng.uniform(0, 2 * 3.14159265358979));
    if (rng.uniform() < 0.6) {  // rim
      P.row(i) = (c + Vec3f(r * std::cos(t), r * std::sin(t), float(rng.uniform(-w, w)))).transpose();
    } else {  // faces
      const float rr = r * float(std::sqrt(rng.uniform()));
      P.row(i) = (c + Vec3f(rr * std::cos(t), rr * std::sin(t), rng.uniform() < 0.5 ? -w : w)).transpose();
    }
  }
  return P;
}

inline Mat3f rod(const Vec3f& u, float q) { return Eigen::AngleAxisf(q, u.normalized()).toRotationMatrix(); }

struct Synthetic {
  std::vector<pipeline::MotionJoint> joints;  // [0] source, [1..k] targets
  Vec3f axis, pivot;                          // ground truth (source frame)
  std::vector<float> values;                  // per target
  float diag = 0;                             // moving part diagonal
};

struct SynthOptions {
  bool hinge = true;
  int points = 256;
  std::vector<float> values;  // default: hinge -(0.3..1.2) rad, slider 0.08..0.28
  float jitter_rot = 0.06f;   // whole-target rotation about +Y (rad, alternating sign)
  float jitter_t = 0.02f;     // whole-target translation magnitude
  float scale = 0.03f;        // mild anisotropic scaling of each target (both parts)
  float door_half_thickness = 0.015f;
  bool solid_base = false;  // base points throughout the volume (internal geometry)
  uint64_t seed = 7;
};

// Door: front slab of a cabinet hinged on its left vertical edge (axis +Y); opens outward for
// negative angles. Drawer: a box in the cabinet's front that slides along +Z.
inline Synthetic make_synthetic(const SynthOptions& o) {
  Synthetic s;
  Rng rng(o.seed);
  const Vec3f base_c(0, 0.4f, 0), base_h(0.25f, 0.4f, 0.18f);  // plinth inside
  Vec3f mov_c, mov_h;
  if (o.hinge) {
    mov_c = Vec3f(0, 0.4f, base_h[2] + o.door_half_thickness), mov_h = Vec3f(0.25f, 0.35f, o.door_half_thickness);
    s.axis = Vec3f::UnitY();
    s.pivot = Vec3f(-0.25f, 0.4f, base_h[2] + o.door_half_thickness);
    s.values = o.values.empty() ? std::vector<float>{-0.3f, -0.55f, -0.8f, -1.0f, -1.2f} : o.values;
  } else {  // front panel 0.01 proud of the cabinet front
    mov_c = Vec3f(0, 0.55f, base_h[2] + 0.01f - 0.14f), mov_h = Vec3f(0.2f, 0.1f, 0.14f);
    s.axis = Vec3f::UnitZ();
    s.pivot = mov_c;
    s.values = o.values.empty() ? std::vector<float>{0.08f, 0.13f, 0.18f, 0.23f, 0.28f} : o.values;
  }
  s.diag = 2 * mov_h.norm();
  auto make = [&](float q, int idx) {
    Points M = box_surface(mov_c, mov_h, o.points, rng);
    // the cabinet plus a plinth block at its back-left corner: breaks the footprint's
    // symmetry, so that pre-alignment about +Y has one answer
    Points B = box_surface(base_c, base_h, o.points, rng);
    if (!o.hinge) {  // the drawer's opening: resample front-face points inside its outline
      auto in_hole = [&](const Vec3f& p) {
        return std::abs(p[2] - (base_c[2] + base_h[2])) < 1e-6f && std::abs(p[0] - mov_c[0]) < mov_h[0] &&
               std::abs(p[1] - mov_c[1]) < mov_h[1];
      };
      for (Eigen::Index i = 0; i < B.rows(); ++i)
        while (in_hole(B.row(i).transpose())) B.row(i) = box_surface(base_c, base_h, 1, rng).row(0);
    }
    {
      const int nb = o.points / 6;
      const Points blk = box_surface(Vec3f(-0.17f, 0.08f, -0.10f), Vec3f(0.08f, 0.08f, 0.08f), nb, rng);
      B.bottomRows(nb) = blk;
    }
    if (o.solid_base)
      for (Eigen::Index i = 0; i < B.rows(); ++i)
        for (int a = 0; a < 3; ++a) B(i, a) = base_c[a] + float(rng.uniform(-1, 1)) * base_h[a];
    if (idx > 0) {
      for (Eigen::Index i = 0; i < M.rows(); ++i) {
        const Vec3f p = M.row(i).transpose();
        M.row(i) = (o.hinge ? Vec3f(rod(s.axis, q) * (p - s.pivot) + s.pivot) : Vec3f(p + q * s.axis)).transpose();
      }
      // whole-object jitter: mild scaling about the base centre, rotation about +Y, translation
      const float sg = (idx % 2) ? 1.0f : -1.0f;
      const Vec3f sc(1 + o.scale * sg, 1 - 0.5f * o.scale * sg, 1 + 0.7f * o.scale);
      const Mat3f R = rod(Vec3f::UnitY(), sg * o.jitter_rot * (0.5f + 0.1f * float(idx)));
      const Vec3f t = o.jitter_t * Vec3f(std::cos(1.3f * float(idx)), 0.3f, std::sin(1.3f * float(idx)));
      for (Points* P : {&M, &B})
        for (Eigen::Index i = 0; i < P->rows(); ++i) {
          const Vec3f p = P->row(i).transpose();
          P->row(i) = (R * (sc.cwiseProduct(p - base_c) + base_c) + t).transpose();
        }
    }
    return pipeline::make_motion_joint(std::move(M), std::move(B));
  };
  s.joints.push_back(make(0, 0));
  for (size_t i = 0; i < s.values.size(); ++i) s.joints.push_back(make(s.values[i], int(i) + 1));
  return s;
}

// Axis error in degrees (sign-free) and pivot distance to the true axis line.
inline float axis_error_deg(const Vec3f& a, const Vec3f& gt) {
  const float c = std::min(1.0f, std::abs(a.normalized().dot(gt.normalized())));
  return std::acos(c) * 180.0f / 3.14159265f;
}
inline float line_distance(const Vec3f& p, const Vec3f& pivot, const Vec3f& axis) {
  const Vec3f d = p - pivot, u = axis.normalized();
  return (d - d.dot(u) * u).norm();
}

}  // namespace ukmd::test
