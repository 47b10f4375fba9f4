#include "ukmd/pipeline/load/pose.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include <Eigen/Geometry>

#include "ukmd/engine/check.h"
#include "ukmd/engine/convex_hull.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/sampling.h"

namespace ukmd::pipeline {

Mat3d rotation_about(const Vec3d& axis, double angle) {
  const double len = axis.norm();
  UKMD_CHECK(len > 0.0 && std::isfinite(len), "[pipeline] rotation about a zero or non-finite axis");
  return Eigen::AngleAxisd(angle, axis / len).toRotationMatrix();
}

void rotate_points(Points& X, const Vec3d& axis, const Vec3d& center, double angle) {
  const Mat3d R = rotation_about(axis, angle);
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Vec3d x = X.row(i).transpose().cast<double>();
    X.row(i) = (R * (x - center) + center).cast<float>().transpose();
  }
}

void translate_points(Points& X, const Vec3d& offset) {
  for (Eigen::Index i = 0; i < X.rows(); ++i)
    X.row(i) = (X.row(i).transpose().cast<double>() + offset).cast<float>().transpose();
}

namespace {
// Area of the x-z convex hull of the rows of P whose y lies below `height`.
double footprint_below(const Points& P, double height) {
  Eigen::Matrix<double, Eigen::Dynamic, 2> Q(P.rows(), 2);
  Eigen::Index n = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    if (P(i, 1) < height) Q.row(n++) << P(i, 0), P(i, 2);
  Q.conservativeResize(n, 2);
  if (n < 3) return 0.0;
  const std::vector<int32_t> h = convex_hull_2d(Q);
  double twice = 0;  // shoelace
  for (size_t i = 0; i < h.size(); ++i) {
    const auto a = Q.row(h[i]), b = Q.row(h[(i + 1) % h.size()]);
    twice += a(0) * b(1) - a(1) * b(0);
  }
  return 0.5 * std::abs(twice);
}
}  // namespace

GroundContact label_roots(const std::vector<const Mesh*>& meshes, int samples, double band, const Rng& rng) {
  const size_t n = meshes.size();
  std::vector<Points> P(n);
  std::vector<double> lo(n), hi(n);
  parallel_for(0, static_cast<int64_t>(n), [&](int64_t k) {
    Rng r = rng.split(static_cast<uint64_t>(k));
    P[k] = sample_surface(*meshes[k], samples, r);
    lo[k] = P[k].col(1).minCoeff();
    hi[k] = P[k].col(1).maxCoeff();
  });
  const double h_min = *std::min_element(lo.begin(), lo.end());
  const double h_max = *std::max_element(hi.begin(), hi.end());
  const double ground = h_min + band * (h_max - h_min);
  GroundContact g{std::vector<bool>(n), std::vector<double>(n, 0.0)};
  for (size_t k = 0; k < n; ++k) {
    g.root[k] = lo[k] < ground;
    if (g.root[k]) g.footprint[k] = footprint_below(P[k], ground);
  }
  return g;
}

std::vector<std::vector<int32_t>> vary_pose(std::vector<Mesh>& meshes, std::vector<GroundTruth>& gt,
                                            const std::vector<bool>& is_root, const PartGraph& pre, int level,
                                            bool fix_child_centre, const Rng& rng) {
  const int32_t n = static_cast<int32_t>(meshes.size());
  UKMD_CHECK(gt.size() == meshes.size() && is_root.size() == meshes.size() && pre.size() == n,
             "[pipeline] vary_pose: " << meshes.size() << " meshes, " << gt.size() << " GT, " << is_root.size()
                                      << " labels, graph of " << pre.size());
  const std::vector<int32_t> cut = articulation_points(pre);  // of the unposed graph, once
  std::vector<std::vector<int32_t>> carried(static_cast<size_t>(n));
  for (int32_t p = 0; p < n; ++p) {
    if (!gt[p].movable()) continue;
    std::vector<int32_t>& A = carried[p];
    if (!is_root[p] && std::binary_search(cut.begin(), cut.end(), p)) A = root_free_components(pre, p, is_root);
    Rng r = rng.split(static_cast<uint64_t>(p));
    const double lo = gt[p].min * 0.2 * level, hi = gt[p].max * 0.2 * level;
    const double s = lo + r.uniform() * (hi - lo);
    gt[p].pose_offset = s;
    if (s == 0.0) continue;
    const Vec3d axis = gt[p].axis, centre = gt[p].center;
    if (gt[p].type == MotionType::kRotation) {
      const Mat3d R = rotation_about(axis, s);
      rotate_points(meshes[p].V, axis, centre, s);
      for (int32_t q : A) {
        rotate_points(meshes[q].V, axis, centre, s);
        if (!gt[q].movable()) continue;  // static parts carry no axis (the reference would throw)
        gt[q].center = R * (gt[q].center - centre) + centre;
        gt[q].axis = (R * gt[q].axis).normalized();
      }
    } else {
      const Vec3d t = axis * s;
      translate_points(meshes[p].V, t);
      for (int32_t q : A) {
        translate_points(meshes[q].V, t);
        if (!gt[q].movable()) continue;
        gt[q].center = fix_child_centre ? Vec3d(gt[q].center + t) : Vec3d(centre + t);
      }
    }
  }
  return carried;
}

double apply_up_rotation(std::vector<Mesh>& meshes, std::vector<GroundTruth>& gt, Rng& rng) {
  const double phi = rng.uniform(0.0, 2.0 * std::numbers::pi);
  const Vec3d up = Vec3d::UnitY();
  const Mat3d R = rotation_about(up, phi);
  for (Mesh& m : meshes) rotate_points(m.V, up, Vec3d::Zero(), phi);
  for (GroundTruth& g : gt) {
    if (!g.movable()) continue;
    g.axis = (R * g.axis).normalized();
    g.center = R * g.center;
  }
  return phi;
}

}  // namespace ukmd::pipeline
