// Points against an oriented box, and the swept-box loss terms of pipeline/METHOD.md §4.5-4.7,
// each as a forward value plus an analytic backward (vectorised over points).
// A box (R, c, z) has local coordinates u = R^T (x - c). Per point:
//   inside depth  min_a (z_a - |u_a|) when u is inside, else 0;
//   pen           the §4.5 collision depth: min_a (z_a - |u_a|) when every z_a - |u_a| >= 0.001
//                 (the threshold jump is kept, as in the reference), else 0;
//   out^2         sum_a max(0, |u_a| - z_a)^2, the squared distance to the box (0 inside).
// A motion moves the box from its rest pose by the fraction t of a hinge (rotation by t*theta
// about the unit axis a/|a| through the pivot p: x -> Rod(a, t theta)(x - p) + p) or a slider
// (translation by t*d*a/|a|). Path terms average over the fractions (i/10, i = 1..9) and
// divide by 10 once more, as the reference does (§4.5 "Path sampling").
// Everything is templated on the scalar (float for the pipeline, double for gradient checks).
// Gradients accumulate (+=). Thread safety: pure functions; the batch runs parallel_for over
// joints with one writer per output, so results do not depend on the thread count.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "ukmd/engine/chamfer.h"  // PointsT
#include "ukmd/engine/types.h"

namespace ukmd {

template <class T>
using Vec3T = Eigen::Matrix<T, 3, 1>;
template <class T>
using Mat3T = Eigen::Matrix<T, 3, 3>;

template <class T>
struct OrientedBox {
  Mat3T<T> R = Mat3T<T>::Identity();  // columns: box axes, world frame (a rotation)
  Vec3T<T> c = Vec3T<T>::Zero();      // centre
  Vec3T<T> z = Vec3T<T>::Zero();      // half-extents
  OrientedBox() = default;
  OrientedBox(const Mat3T<T>& R_, const Vec3T<T>& c_, const Vec3T<T>& z_) : R(R_), c(c_), z(z_) {}
  explicit OrientedBox(const Box& b) : R(b.R.cast<T>()), c(b.c.cast<T>()), z(b.z.cast<T>()) {}
};

// The joint motion at fraction 1: hinge uses axis, pivot, amount = theta (radians); slider
// uses axis and amount = d (dataset units; pivot unused). axis need not be unit (|axis| > 0).
template <class T>
struct BoxMotion {
  MotionType type = MotionType::kRotation;  // kRotation (hinge) or kTranslation (slider)
  Vec3T<T> axis = Vec3T<T>::UnitY();
  Vec3T<T> pivot = Vec3T<T>::Zero();
  T amount = 0;
};

// Gradients w.r.t. the motion and the rest box (centre, extents); the box frame R is data.
template <class T>
struct MotionGrad {
  Vec3T<T> axis = Vec3T<T>::Zero();
  Vec3T<T> pivot = Vec3T<T>::Zero();
  T amount = 0;
  Vec3T<T> centre = Vec3T<T>::Zero();
  Vec3T<T> extents = Vec3T<T>::Zero();
};

// Reference constants (§4.5, §11): sample_along_path = 10 -> fractions i/10, i = 1..9, and
// the extra division by 10; collision threshold 0.001; BoxDetach k = 50; PcDetach k = 10,
// r = 0.01 (subtracts r * k).
template <class T>
struct SweepOptions {
  std::vector<T> fractions = {T(0.1), T(0.2), T(0.3), T(0.4), T(0.5), T(0.6), T(0.7), T(0.8), T(0.9)};
  T path_divisor = 10;
  T pen_threshold = T(0.001);
  int64_t box_detach_k = 50;
  int64_t contact_k = 10;
  T contact_r = T(0.01);
};

// ---- per point ---------------------------------------------------------------------------
// u local coordinates, z half-extents.
template <class T>
T inside_depth(const Vec3T<T>& u, const Vec3T<T>& z) {
  const Vec3T<T> e = z - u.cwiseAbs();
  return e.minCoeff() >= 0 ? e.minCoeff() : T(0);
}
template <class T>
T outside_sq_dist(const Vec3T<T>& u, const Vec3T<T>& z) {
  return (u.cwiseAbs() - z).cwiseMax(T(0)).squaredNorm();
}

// X #X x 3 world points; inside (#X, may be empty) gets inside_depth, outside_sq (#X, may
// be empty) gets outside_sq_dist of each point against the box.
template <class T>
void box_distances(const PointsT<T>& X, const OrientedBox<T>& box, std::span<T> inside, std::span<T> outside_sq);

// out^2(p, box) for one point p (3), with gradients to p, the box centre and the extents
// (each may be null; accumulated, times g). §4.6 L_cdet = 5 * this(pivot, rest box) / 10.
template <class T>
T point_outside_sq_dist(const Vec3T<T>& p, const OrientedBox<T>& box, Vec3T<T>* dp = nullptr, Vec3T<T>* dc = nullptr,
                        Vec3T<T>* dz = nullptr, T g = T(1));

// ---- one box pose (the kernel of the swept collision) --------------------------------------
// Points xs, ys, zs (n each, structure of arrays) against a box whose local coordinates are an
// affine map of world points, u = A x + b (for the rest box A = R^T, b = -R^T c; a moved box
// folds its motion into A and b). Returns sum_x pen(u)^2 with the depth threshold thr. With
// grad, scale * its gradient is accumulated: dA = sum_x G_u x^T, db = sum_x G_u, dz to the
// half-extents z, where G_u = dpen^2/du on the nearest-face axis (first on ties).
template <class T>
struct BoxPoseGrad {
  Mat3T<T> dA = Mat3T<T>::Zero();
  Vec3T<T> db = Vec3T<T>::Zero();
  Vec3T<T> dz = Vec3T<T>::Zero();
};
template <class T>
T box_penetration(const T* xs, const T* ys, const T* zs, int64_t n, const Mat3T<T>& A, const Vec3T<T>& b,
                  const Vec3T<T>& z, T thr, BoxPoseGrad<T>* grad = nullptr, T scale = T(1));

// ---- swept terms (one joint) ---------------------------------------------------------------
// X #X x 3 points (the base cloud B_s, world/source frame); box the rest pose of the moving
// box. Returns Col = (1 / divisor) * mean_t sum_x pen(x; box moved by fraction t)^2. When grad
// (motion, box centre, extents) and/or dX (#X x 3) are given, g * dCol is accumulated.
template <class T>
T swept_collision(const PointsT<T>& X, const OrientedBox<T>& box, const BoxMotion<T>& motion,
                  const SweepOptions<T>& opt, MotionGrad<T>* grad = nullptr, PointsT<T>* dX = nullptr, T g = T(1));

// (1 / divisor) * mean_t BoxDetach(X, box moved by t): mean of the box_detach_k smallest
// out^2 of X to the moved box (§4.7 L_det without its weight; ties: lower index first).
template <class T>
T swept_box_detach(const PointsT<T>& X, const OrientedBox<T>& box, const BoxMotion<T>& motion,
                   const SweepOptions<T>& opt, MotionGrad<T>* grad = nullptr, PointsT<T>* dX = nullptr, T g = T(1));

// Hinge only (§4.6 L_det without its weight): (1 / divisor) * mean_t relu(sum of the
// contact_k smallest min_b |Rod_t(m - p) + p - b| over m in Cm, minus contact_r * contact_k).
// Cm #Cm x 3 moving contact points, Cb #Cb x 3 base contact points; dCm, dCb optional.
template <class T>
T swept_contact_detach(const PointsT<T>& Cm, const PointsT<T>& Cb, const BoxMotion<T>& motion,
                       const SweepOptions<T>& opt, MotionGrad<T>* grad = nullptr, PointsT<T>* dCm = nullptr,
                       PointsT<T>* dCb = nullptr, T g = T(1));

// ---- batch over joints (float) ---------------------------------------------------------------
// X concatenated base clouds with offsets off (#joints + 1); boxes, motions #joints.
// values[j] = swept_collision of joint j. grads: empty (no backward) or #joints entries,
// overwritten with dvalues[j] (times g[j], g empty meaning 1); dX (#X x 3) optional, +=.
void swept_collision_batch(const Points& X, std::span<const int64_t> off, std::span<const OrientedBox<float>> boxes,
                           std::span<const BoxMotion<float>> motions, const SweepOptions<float>& opt,
                           std::span<float> values, std::span<MotionGrad<float>> grads = {}, Points* dX = nullptr,
                           std::span<const float> g = {});

// ---- mean of the k smallest ----------------------------------------------------------------
// values #n (n >= 1), k >= 1; uses k' = min(k, n). Returns the mean of the k' smallest values,
// ties broken toward the lower index (so the chosen set is unique). selected (optional) gets
// their indices ordered by (value, index). O(n) average (nth_element).
// bound (optional): the caller's guess of a value at or above the k'-th smallest, kept from the
// last call on values that change little between calls (an optimiser's steps). When at least
// k' values are at or below it, only those are selected among; the result is the same with or
// without a bound, only found faster. On return it holds 1.5 x the k'-th smallest value.
// work (optional): scratch kept by a caller that calls often (no allocation per call).
template <class T>
struct KSmallestWork {
  std::vector<int32_t> cand;
  std::vector<T> v;
  std::vector<std::pair<T, int32_t>> keyed;
};
template <class T>
T mean_k_smallest(std::span<const T> values, int64_t k, std::vector<int32_t>* selected = nullptr, T* bound = nullptr,
                  KSmallestWork<T>* work = nullptr);
// dvalues (#n) += g / k' at each selected index.
template <class T>
void mean_k_smallest_backward(std::span<const int32_t> selected, T g, std::span<T> dvalues);

// Rod(a/|a|, phi) and its backward: given dK = dL/dK (3x3), accumulates dL/da (through the
// normalisation) into da and dL/dphi into dphi. a (3), |a| > 0.
template <class T>
Mat3T<T> rodrigues(const Vec3T<T>& a, T phi);
template <class T>
void rodrigues_backward(const Vec3T<T>& a, T phi, const Mat3T<T>& dK, Vec3T<T>& da, T& dphi);

}  // namespace ukmd
