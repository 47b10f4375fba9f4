#include "ukmd/engine/penetration.h"

#include <algorithm>
#include <limits>
#include <numeric>

#include "ukmd/engine/check.h"
#include "ukmd/engine/parallel.h"

namespace ukmd {

template <class T>
Mat3T<T> rodrigues(const Vec3T<T>& a, T phi) {
  const Vec3T<T> u = a.normalized();
  Mat3T<T> Kx;
  Kx << 0, -u.z(), u.y(), u.z(), 0, -u.x(), -u.y(), u.x(), 0;
  // K = cos(phi) I + sin(phi) [u]x + (1 - cos(phi)) u u^T
  return std::cos(phi) * Mat3T<T>::Identity() + std::sin(phi) * Kx + (1 - std::cos(phi)) * u * u.transpose();
}

template <class T>
void rodrigues_backward(const Vec3T<T>& a, T phi, const Mat3T<T>& dK, Vec3T<T>& da, T& dphi) {
  const T n = a.norm();
  const Vec3T<T> u = a / n;
  const T s = std::sin(phi), c = std::cos(phi);
  Mat3T<T> Kx;
  Kx << 0, -u.z(), u.y(), u.z(), 0, -u.x(), -u.y(), u.x(), 0;
  // dK/dphi = -sin I + cos [u]x + sin u u^T
  dphi += (dK.cwiseProduct(-s * Mat3T<T>::Identity() + c * Kx + s * u * u.transpose())).sum();
  // <dK, [e_k]x> = skew part; d(u u^T)/du_k contributes (dK u + dK^T u)_k
  const Vec3T<T> skew(dK(2, 1) - dK(1, 2), dK(0, 2) - dK(2, 0), dK(1, 0) - dK(0, 1));
  const Vec3T<T> du = s * skew + (1 - c) * (dK * u + dK.transpose() * u);
  // u = a / |a|: du/da = (I - u u^T) / |a|
  da += (du - u * u.dot(du)) / n;
}

namespace {

// The moved box as an affine map of world points to its local frame: u = A x + b, and what
// the backward of that map needs.
template <class T>
struct StepMap {
  Mat3T<T> A;
  Vec3T<T> b;
  Mat3T<T> K;  // hinge rotation at this step (identity for a slider)
  T t, phi;
};

template <class T>
StepMap<T> step_map(const OrientedBox<T>& box, const BoxMotion<T>& m, T t) {
  StepMap<T> s;
  s.t = t;
  s.phi = t * m.amount;
  if (m.type == MotionType::kRotation) {
    // box moved: R' = K R, c' = K (c - p) + p  =>  u = R^T K^T (x - p) - R^T (c - p)
    s.K = rodrigues(m.axis, s.phi);
    s.A = box.R.transpose() * s.K.transpose();
    s.b = -s.A * m.pivot - box.R.transpose() * (box.c - m.pivot);
  } else {
    // box moved: c' = c + t d a/|a|  =>  u = R^T (x - c - t d a/|a|)
    s.K = Mat3T<T>::Identity();
    s.A = box.R.transpose();
    s.b = -box.R.transpose() * (box.c + s.phi * m.axis.normalized());
  }
  return s;
}

// Gradients accumulated over steps before the axis normalisation is undone once.
template <class T>
struct StepAcc {
  Vec3T<T> da = Vec3T<T>::Zero();  // w.r.t. the raw axis
  Vec3T<T> dp = Vec3T<T>::Zero();
  Vec3T<T> dc = Vec3T<T>::Zero();
  Vec3T<T> dz = Vec3T<T>::Zero();
  T damount = 0;
};

// Backward of u = A x + b given dA = sum G_u x^T and db = sum G_u.
template <class T>
void step_backward(const OrientedBox<T>& box, const BoxMotion<T>& m, const StepMap<T>& s, const Mat3T<T>& dA_in,
                   const Vec3T<T>& db, StepAcc<T>& acc) {
  const Vec3T<T> Rdb = box.R * db;
  if (m.type == MotionType::kRotation) {
    // b = -A p - R^T c + R^T p
    const Mat3T<T> dA = dA_in - db * m.pivot.transpose();
    acc.dp += -s.A.transpose() * db + Rdb;
    acc.dc -= Rdb;
    // A = R^T K^T  =>  dK = dA^T R^T
    const Mat3T<T> dK = dA.transpose() * box.R.transpose();
    T dphi = 0;
    rodrigues_backward(m.axis, s.phi, dK, acc.da, dphi);
    acc.damount += s.t * dphi;
  } else {
    // b = -R^T c - t d R^T a/|a|
    acc.dc -= Rdb;
    const T n = m.axis.norm();
    const Vec3T<T> u = m.axis / n;
    acc.damount -= s.t * u.dot(Rdb);
    const Vec3T<T> du = -s.phi * Rdb;
    acc.da += (du - u * u.dot(du)) / n;
  }
}

template <class T>
void check_motion(const BoxMotion<T>& m) {
  UKMD_CHECK(m.axis.norm() > 0, "[penetration] zero motion axis");
}

template <class T>
T sgn(T v) {
  return v > 0 ? T(1) : (v < 0 ? T(-1) : T(0));  // d|x|/dx at 0 is 0, as in PyTorch
}

// Points as SoA so that the per-step loops vectorise.
template <class T>
struct Soa3 {
  std::vector<T> x, y, z;
  explicit Soa3(const PointsT<T>& P) : x(size_t(P.rows())), y(size_t(P.rows())), z(size_t(P.rows())) {
    for (Eigen::Index i = 0; i < P.rows(); ++i) x[size_t(i)] = P(i, 0), y[size_t(i)] = P(i, 1), z[size_t(i)] = P(i, 2);
  }
  Soa3(const T* p, int64_t n) : x(size_t(n)), y(size_t(n)), z(size_t(n)) {
    for (int64_t i = 0; i < n; ++i) x[size_t(i)] = p[3 * i], y[size_t(i)] = p[3 * i + 1], z[size_t(i)] = p[3 * i + 2];
  }
};

// One box pose over n points: returns sum pen^2; with Grad, w = scale * 2 pen gives
// G_u = -w sgn(u_a*) e_a* on the nearest-face axis a* (first on ties), G_z = +w there, summed
// into dA, db, dz; with PointGrad also the per-point world gradients A^T G_u into gx, gy, gz.
template <class T, bool Grad, bool PointGrad>
T collision_step(const T* xs, const T* ys, const T* zs, int64_t n, const Mat3T<T>& A, const Vec3T<T>& b,
                 const Vec3T<T>& zext, T thr, T scale, Mat3T<T>& dA, Vec3T<T>& db, Vec3T<T>& dz, T* gx, T* gy, T* gz) {
  const T a00 = A(0, 0), a01 = A(0, 1), a02 = A(0, 2), a10 = A(1, 0), a11 = A(1, 1), a12 = A(1, 2), a20 = A(2, 0),
          a21 = A(2, 1), a22 = A(2, 2);
  const T b0 = b(0), b1 = b(1), b2 = b(2), z0 = zext(0), z1 = zext(1), z2 = zext(2);
  T val = 0, s0 = 0, s1 = 0, s2 = 0, q0 = 0, q1 = 0, q2 = 0;
  T m00 = 0, m01 = 0, m02 = 0, m10 = 0, m11 = 0, m12 = 0, m20 = 0, m21 = 0, m22 = 0;
#pragma omp simd reduction(+ : val, s0, s1, s2, q0, q1, q2, m00, m01, m02, m10, m11, m12, m20, m21, m22)
  for (int64_t i = 0; i < n; ++i) {
    const T x = xs[i], y = ys[i], z = zs[i];
    const T u0 = a00 * x + a01 * y + a02 * z + b0;
    const T u1 = a10 * x + a11 * y + a12 * z + b1;
    const T u2 = a20 * x + a21 * y + a22 * z + b2;
    const T e0 = z0 - std::abs(u0), e1 = z1 - std::abs(u1), e2 = z2 - std::abs(u2);
    // nearest face axis as 0/1 weights (first on ties): branch-free, so the loop vectorises
    const T f0 = (e0 <= e1 && e0 <= e2) ? T(1) : T(0);
    const T f1 = (1 - f0) * ((e1 <= e2) ? T(1) : T(0));
    const T f2 = 1 - f0 - f1;
    const T emin = f0 * e0 + f1 * e1 + f2 * e2;
    const T pen = emin >= thr ? emin : T(0);
    val += pen * pen;
    if constexpr (Grad) {
      const T w = scale * 2 * pen;
      const T g0 = -w * f0 * sgn(u0), g1 = -w * f1 * sgn(u1), g2 = -w * f2 * sgn(u2);
      s0 += g0, s1 += g1, s2 += g2;
      q0 += w * f0, q1 += w * f1, q2 += w * f2;
      m00 += g0 * x, m01 += g0 * y, m02 += g0 * z;
      m10 += g1 * x, m11 += g1 * y, m12 += g1 * z;
      m20 += g2 * x, m21 += g2 * y, m22 += g2 * z;
      if constexpr (PointGrad) {
        gx[i] += a00 * g0 + a10 * g1 + a20 * g2;
        gy[i] += a01 * g0 + a11 * g1 + a21 * g2;
        gz[i] += a02 * g0 + a12 * g1 + a22 * g2;
      }
    }
  }
  if constexpr (Grad) {
    dA(0, 0) += m00, dA(0, 1) += m01, dA(0, 2) += m02;
    dA(1, 0) += m10, dA(1, 1) += m11, dA(1, 2) += m12;
    dA(2, 0) += m20, dA(2, 1) += m21, dA(2, 2) += m22;
    db += Vec3T<T>(s0, s1, s2);
    dz += Vec3T<T>(q0, q1, q2);
  }
  return val;
}

template <class T>
void finish_grad(const BoxMotion<T>& m, const StepAcc<T>& acc, MotionGrad<T>& grad) {
  grad.axis += acc.da;
  grad.pivot += m.type == MotionType::kRotation ? acc.dp : Vec3T<T>::Zero();
  grad.amount += acc.damount;
  grad.centre += acc.dc;
  grad.extents += acc.dz;
}

// The core of swept_collision over raw SoA arrays (shared by the batch).
template <class T>
T swept_collision_soa(const Soa3<T>& P, const OrientedBox<T>& box, const BoxMotion<T>& motion,
                      const SweepOptions<T>& opt, MotionGrad<T>* grad, T* gx, T* gy, T* gz, T g) {
  check_motion(motion);
  UKMD_CHECK(!opt.fractions.empty(), "[penetration] no sweep fractions");
  const auto n = static_cast<int64_t>(P.x.size());
  const T scale = g / (static_cast<T>(opt.fractions.size()) * opt.path_divisor);
  T total = 0;
  StepAcc<T> acc;
  const bool want = grad || gx;
  std::vector<T> scratch;  // per-point gradients nobody asked for still need a home
  if (want && !gx) scratch.assign(3 * static_cast<size_t>(n), T(0)), gx = scratch.data(), gy = gx + n, gz = gy + n;
  for (T t : opt.fractions) {
    const StepMap<T> s = step_map(box, motion, t);
    Mat3T<T> dA = Mat3T<T>::Zero();
    Vec3T<T> db = Vec3T<T>::Zero();
    if (want) {
      total += collision_step<T, true, true>(P.x.data(), P.y.data(), P.z.data(), n, s.A, s.b, box.z, opt.pen_threshold,
                                             scale, dA, db, acc.dz, gx, gy, gz);
      if (grad) step_backward(box, motion, s, dA, db, acc);
    } else {
      total += collision_step<T, false, false>(P.x.data(), P.y.data(), P.z.data(), n, s.A, s.b, box.z,
                                               opt.pen_threshold, scale, dA, db, acc.dz, nullptr, nullptr, nullptr);
    }
  }
  if (grad) finish_grad(motion, acc, *grad);
  return total / (static_cast<T>(opt.fractions.size()) * opt.path_divisor);
}

template <class T>
void scatter_soa_grad(const std::vector<T>& gx, const std::vector<T>& gy, const std::vector<T>& gz, PointsT<T>& dX) {
  for (Eigen::Index i = 0; i < dX.rows(); ++i) {
    dX(i, 0) += gx[size_t(i)], dX(i, 1) += gy[size_t(i)], dX(i, 2) += gz[size_t(i)];
  }
}

}  // namespace

template <class T>
T box_penetration(const T* xs, const T* ys, const T* zs, int64_t n, const Mat3T<T>& A, const Vec3T<T>& b,
                  const Vec3T<T>& z, T thr, BoxPoseGrad<T>* grad, T scale) {
  if (grad)  // the kernel accumulates into the sums itself
    return collision_step<T, true, false>(xs, ys, zs, n, A, b, z, thr, scale, grad->dA, grad->db, grad->dz, nullptr,
                                          nullptr, nullptr);
  Mat3T<T> dA;  // unused without a gradient
  Vec3T<T> db, dz;
  return collision_step<T, false, false>(xs, ys, zs, n, A, b, z, thr, scale, dA, db, dz, nullptr, nullptr, nullptr);
}

template <class T>
void box_distances(const PointsT<T>& X, const OrientedBox<T>& box, std::span<T> inside, std::span<T> outside_sq) {
  UKMD_CHECK(inside.empty() || static_cast<Eigen::Index>(inside.size()) == X.rows(), "[penetration] inside size");
  UKMD_CHECK(outside_sq.empty() || static_cast<Eigen::Index>(outside_sq.size()) == X.rows(),
             "[penetration] outside size");
  const Mat3T<T> Rt = box.R.transpose();
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Vec3T<T> u = Rt * (X.row(i).transpose() - box.c);
    if (!inside.empty()) inside[size_t(i)] = inside_depth<T>(u, box.z);
    if (!outside_sq.empty()) outside_sq[size_t(i)] = outside_sq_dist<T>(u, box.z);
  }
}

template <class T>
T point_outside_sq_dist(const Vec3T<T>& p, const OrientedBox<T>& box, Vec3T<T>* dp, Vec3T<T>* dc, Vec3T<T>* dz, T g) {
  const Vec3T<T> u = box.R.transpose() * (p - box.c);
  Vec3T<T> o, gu;
  for (int a = 0; a < 3; ++a) {
    o(a) = std::max(T(0), std::abs(u(a)) - box.z(a));
    gu(a) = 2 * o(a) * sgn(u(a)) * g;  // d/du_a max(0, |u_a| - z_a)^2
  }
  if (dp) *dp += box.R * gu;
  if (dc) *dc -= box.R * gu;
  if (dz) *dz -= 2 * g * o;
  return o.squaredNorm();
}

template <class T>
T swept_collision(const PointsT<T>& X, const OrientedBox<T>& box, const BoxMotion<T>& motion,
                  const SweepOptions<T>& opt, MotionGrad<T>* grad, PointsT<T>* dX, T g) {
  const Soa3<T> P(X);
  std::vector<T> gx, gy, gz;
  if (dX) {
    UKMD_CHECK_EQ(dX->rows(), X.rows(), "[penetration] dX rows");
    gx.assign(size_t(X.rows()), T(0)), gy = gx, gz = gx;
  }
  const T v = swept_collision_soa(P, box, motion, opt, grad, dX ? gx.data() : nullptr, gy.data(), gz.data(), g);
  if (dX) scatter_soa_grad(gx, gy, gz, *dX);
  return v;
}

template <class T>
T swept_box_detach(const PointsT<T>& X, const OrientedBox<T>& box, const BoxMotion<T>& motion,
                   const SweepOptions<T>& opt, MotionGrad<T>* grad, PointsT<T>* dX, T g) {
  check_motion(motion);
  UKMD_CHECK(X.rows() > 0, "[penetration] empty cloud");
  UKMD_CHECK(!opt.fractions.empty(), "[penetration] no sweep fractions");
  if (dX) UKMD_CHECK_EQ(dX->rows(), X.rows(), "[penetration] dX rows");
  const Soa3<T> P(X);
  const int64_t n = X.rows();
  const T inv_steps = T(1) / (static_cast<T>(opt.fractions.size()) * opt.path_divisor);
  const auto un = static_cast<size_t>(n);
  std::vector<T> out2(un), u0(un), u1(un), u2(un);
  std::vector<int32_t> sel;
  StepAcc<T> acc;
  T total = 0;
  for (T t : opt.fractions) {
    const StepMap<T> s = step_map(box, motion, t);
    for (int64_t i = 0; i < n; ++i) {  // vectorised by the compiler
      const size_t k = size_t(i);
      const T x = P.x[k], y = P.y[k], z = P.z[k];
      u0[k] = s.A(0, 0) * x + s.A(0, 1) * y + s.A(0, 2) * z + s.b(0);
      u1[k] = s.A(1, 0) * x + s.A(1, 1) * y + s.A(1, 2) * z + s.b(1);
      u2[k] = s.A(2, 0) * x + s.A(2, 1) * y + s.A(2, 2) * z + s.b(2);
      const T o0 = std::max(T(0), std::abs(u0[k]) - box.z(0)), o1 = std::max(T(0), std::abs(u1[k]) - box.z(1)),
              o2 = std::max(T(0), std::abs(u2[k]) - box.z(2));
      out2[k] = o0 * o0 + o1 * o1 + o2 * o2;
    }
    total += mean_k_smallest<T>(out2, opt.box_detach_k, &sel);
    if (!grad && !dX) continue;
    // each selected point carries g / (k' * steps * divisor); d/du_a out^2 = 2 o_a sgn(u_a)
    const T w = g * inv_steps / static_cast<T>(sel.size());
    Mat3T<T> dA = Mat3T<T>::Zero();
    Vec3T<T> db = Vec3T<T>::Zero();
    for (int32_t i : sel) {
      const size_t k = size_t(i);
      const Vec3T<T> u(u0[k], u1[k], u2[k]);
      Vec3T<T> gu;
      for (int a = 0; a < 3; ++a) {
        const T o = std::max(T(0), std::abs(u(a)) - box.z(a));
        gu(a) = w * 2 * o * sgn(u(a));
        acc.dz(a) -= w * 2 * o;
      }
      const Vec3T<T> x(P.x[k], P.y[k], P.z[k]);
      dA += gu * x.transpose();
      db += gu;
      if (dX) dX->row(i) += (s.A.transpose() * gu).transpose();
    }
    if (grad) step_backward(box, motion, s, dA, db, acc);
  }
  if (grad) finish_grad(motion, acc, *grad);
  return total * inv_steps;
}

template <class T>
T swept_contact_detach(const PointsT<T>& Cm, const PointsT<T>& Cb, const BoxMotion<T>& motion,
                       const SweepOptions<T>& opt, MotionGrad<T>* grad, PointsT<T>* dCm, PointsT<T>* dCb, T g) {
  check_motion(motion);
  UKMD_CHECK(motion.type == MotionType::kRotation, "[penetration] contact detachment is a hinge term");
  UKMD_CHECK(Cm.rows() > 0 && Cb.rows() > 0, "[penetration] empty contact set");
  UKMD_CHECK(!opt.fractions.empty(), "[penetration] no sweep fractions");
  const int64_t nm = Cm.rows(), nb = Cb.rows();
  const T inv_steps = T(1) / (static_cast<T>(opt.fractions.size()) * opt.path_divisor);
  const T margin = opt.contact_r * static_cast<T>(opt.contact_k);
  std::vector<T> dist(static_cast<size_t>(nm));
  std::vector<int32_t> nn(static_cast<size_t>(nm)), sel;
  PointsT<T> M(nm, 3);
  StepAcc<T> acc;
  T total = 0;
  for (T t : opt.fractions) {
    const T phi = t * motion.amount;
    const Mat3T<T> K = rodrigues(motion.axis, phi);
    for (int64_t i = 0; i < nm; ++i) {
      M.row(i) = (K * (Cm.row(i).transpose() - motion.pivot) + motion.pivot).transpose();
      T best = std::numeric_limits<T>::infinity();
      int32_t arg = 0;
      for (int64_t j = 0; j < nb; ++j) {
        const T d = (M.row(i) - Cb.row(j)).squaredNorm();
        if (d < best) best = d, arg = static_cast<int32_t>(j);
      }
      dist[size_t(i)] = std::sqrt(best);
      nn[size_t(i)] = arg;
    }
    const T k_eff = static_cast<T>(std::min<int64_t>(opt.contact_k, nm));
    const T sum = mean_k_smallest<T>(dist, opt.contact_k, &sel) * k_eff;
    const T s = sum - margin;
    if (s <= 0) continue;  // relu
    total += s;
    if (!grad && !dCm && !dCb) continue;
    const T w = g * inv_steps;
    Mat3T<T> dK = Mat3T<T>::Zero();
    Vec3T<T> dm_sum = Vec3T<T>::Zero();
    for (int32_t i : sel) {
      const T d = dist[size_t(i)];
      if (d <= 0) continue;  // d|v|/dv at 0 taken as 0
      // d/dm' |m' - b| = (m' - b) / |m' - b|
      const Vec3T<T> gm = w * (M.row(i) - Cb.row(nn[size_t(i)])).transpose() / d;
      if (dCb) dCb->row(nn[size_t(i)]) -= gm.transpose();
      // m' = K (m - p) + p
      if (dCm) dCm->row(i) += (K.transpose() * gm).transpose();
      dK += gm * (Cm.row(i).transpose() - motion.pivot).transpose();
      dm_sum += gm;
    }
    acc.dp += dm_sum - K.transpose() * dm_sum;
    T dphi = 0;
    rodrigues_backward(motion.axis, phi, dK, acc.da, dphi);
    acc.damount += t * dphi;
  }
  if (grad) {
    grad->axis += acc.da;
    grad->pivot += acc.dp;
    grad->amount += acc.damount;
  }
  return total * inv_steps;
}

void swept_collision_batch(const Points& X, std::span<const int64_t> off, std::span<const OrientedBox<float>> boxes,
                           std::span<const BoxMotion<float>> motions, const SweepOptions<float>& opt,
                           std::span<float> values, std::span<MotionGrad<float>> grads, Points* dX,
                           std::span<const float> g) {
  const auto nj = static_cast<int64_t>(boxes.size());
  UKMD_CHECK_EQ(static_cast<int64_t>(off.size()), nj + 1, "[penetration] offsets per joint");
  UKMD_CHECK_EQ(off.back(), X.rows(), "[penetration] offsets must end at #X");
  UKMD_CHECK_EQ(motions.size(), boxes.size(), "[penetration] one motion per box");
  UKMD_CHECK_EQ(values.size(), boxes.size(), "[penetration] one value per box");
  UKMD_CHECK(grads.empty() || grads.size() == boxes.size(), "[penetration] grads: none or one per box");
  UKMD_CHECK(g.empty() || g.size() == boxes.size(), "[penetration] g: none or one per box");
  if (dX) UKMD_CHECK_EQ(dX->rows(), X.rows(), "[penetration] dX rows");
  parallel_for(0, nj, [&](int64_t j) {
    const size_t sj = size_t(j);
    const int64_t n = off[sj + 1] - off[sj];
    const Soa3<float> P(X.data() + 3 * off[sj], n);
    std::vector<float> gx, gy, gz;
    if (dX) gx.assign(size_t(n), 0.0f), gy = gx, gz = gx;
    MotionGrad<float>* gr = grads.empty() ? nullptr : &grads[sj];
    if (gr) *gr = MotionGrad<float>{};
    values[sj] = swept_collision_soa(P, boxes[sj], motions[sj], opt, gr, dX ? gx.data() : nullptr, gy.data(), gz.data(),
                                     g.empty() ? 1.0f : g[sj]);
    if (dX)
      for (int64_t i = 0; i < n; ++i) {
        (*dX)(off[sj] + i, 0) += gx[size_t(i)];
        (*dX)(off[sj] + i, 1) += gy[size_t(i)];
        (*dX)(off[sj] + i, 2) += gz[size_t(i)];
      }
  });
}

namespace {

// The kk smallest (value, index) keys among the candidates at[0..m) (ascending indices into
// values), appended to idx in index order; returns the kk-th smallest value. The value is
// selected over a plain copy (no indirection), then one pass takes every candidate below it
// and, of those equal to it, the lowest indices.
template <class T, class At>
T select_k(std::span<const T> values, int64_t m, At at, int64_t kk, std::vector<int32_t>& idx, std::vector<T>& v) {
  v.resize(static_cast<size_t>(m));
  for (int64_t j = 0; j < m; ++j) v[size_t(j)] = values[size_t(at(j))];
  std::nth_element(v.begin(), v.begin() + (kk - 1), v.end());
  const T kth = v[size_t(kk - 1)];
  int64_t below = 0;
  for (const T x : v) below += x < kth;
  int64_t ties = kk - below;
  for (int64_t j = 0; j < m; ++j) {
    const int32_t i = at(j);
    const T x = values[size_t(i)];
    if (x < kth || (x == kth && ties-- > 0)) idx.push_back(i);
  }
  return kth;
}

}  // namespace

template <class T>
T mean_k_smallest(std::span<const T> values, int64_t k, std::vector<int32_t>* selected, T* bound,
                  KSmallestWork<T>* work) {
  UKMD_CHECK(!values.empty(), "[mean_k_smallest] empty input");
  UKMD_CHECK(k >= 1, "[mean_k_smallest] k must be >= 1, got " << k);
  const int64_t n = static_cast<int64_t>(values.size());
  const int64_t kk = std::min(k, n);
  std::vector<int32_t> local;
  std::vector<int32_t>& idx = selected ? *selected : local;
  idx.clear();
  KSmallestWork<T> local_work;
  KSmallestWork<T>& wk = work ? *work : local_work;
  const auto key_less = [&](int32_t a, int32_t b) {
    return values[size_t(a)] < values[size_t(b)] || (values[size_t(a)] == values[size_t(b)] && a < b);
  };
  bool nan = false;
  if (kk == n) {
    idx.resize(size_t(n));
    std::iota(idx.begin(), idx.end(), 0);
  } else {
    T kth = 0;
    bool done = false;
    if (bound && std::isfinite(*bound)) {
      // At least kk values at or below the bound: the kk smallest are all among them.
      std::vector<int32_t>& cand = wk.cand;
      cand.resize(size_t(n));
      int64_t m = 0;
      for (int64_t i = 0; i < n; ++i) {  // branch-free: most values are not below the bound
        cand[size_t(m)] = static_cast<int32_t>(i);
        m += values[size_t(i)] <= *bound;
      }
      cand.resize(size_t(m));
      if (m >= kk) {
        kth = select_k(
            values, m, [&](int64_t j) { return cand[size_t(j)]; }, kk, idx, wk.v);
        done = true;
      }
    }
    if (!done)
      kth = select_k(
          values, n, [](int64_t j) { return static_cast<int32_t>(j); }, kk, idx, wk.v);
    if (int64_t(idx.size()) != kk) {  // a NaN among the values: select by the keys themselves
      nan = true;
      idx.resize(size_t(n));
      std::iota(idx.begin(), idx.end(), 0);
      std::nth_element(idx.begin(), idx.begin() + (kk - 1), idx.end(), key_less);
      idx.resize(size_t(kk));
    }
    if (bound) *bound = kth + kth / 2;  // the next call's guess: values move little between calls
  }
  // A fixed summation order, (value, index). Without NaNs the order is unique, so sorting the
  // keys themselves (no indirection) gives the same one.
  if (nan) {
    std::sort(idx.begin(), idx.end(), key_less);
  } else {
    auto& keyed = wk.keyed;
    keyed.resize(idx.size());
    for (size_t j = 0; j < idx.size(); ++j) keyed[j] = {values[size_t(idx[j])], idx[j]};
    std::sort(keyed.begin(), keyed.end(), [](const auto& a, const auto& b) {
      return a.first < b.first || (a.first == b.first && a.second < b.second);
    });
    for (size_t j = 0; j < idx.size(); ++j) idx[j] = keyed[j].second;
  }
  T sum = 0;
  for (int32_t i : idx) sum += values[size_t(i)];
  return sum / static_cast<T>(kk);
}

template <class T>
void mean_k_smallest_backward(std::span<const int32_t> selected, T g, std::span<T> dvalues) {
  if (selected.empty()) return;
  const T w = g / static_cast<T>(selected.size());
  for (int32_t i : selected) dvalues[size_t(i)] += w;
}

#define UKMD_PENETRATION_INSTANTIATE(T)                                                                                \
  template Mat3T<T> rodrigues<T>(const Vec3T<T>&, T);                                                                  \
  template void rodrigues_backward<T>(const Vec3T<T>&, T, const Mat3T<T>&, Vec3T<T>&, T&);                             \
  template void box_distances<T>(const PointsT<T>&, const OrientedBox<T>&, std::span<T>, std::span<T>);                \
  template T box_penetration<T>(const T*, const T*, const T*, int64_t, const Mat3T<T>&, const Vec3T<T>&,               \
                                const Vec3T<T>&, T, BoxPoseGrad<T>*, T);                                               \
  template T point_outside_sq_dist<T>(const Vec3T<T>&, const OrientedBox<T>&, Vec3T<T>*, Vec3T<T>*, Vec3T<T>*, T);     \
  template T swept_collision<T>(const PointsT<T>&, const OrientedBox<T>&, const BoxMotion<T>&, const SweepOptions<T>&, \
                                MotionGrad<T>*, PointsT<T>*, T);                                                       \
  template T swept_box_detach<T>(const PointsT<T>&, const OrientedBox<T>&, const BoxMotion<T>&,                        \
                                 const SweepOptions<T>&, MotionGrad<T>*, PointsT<T>*, T);                              \
  template T swept_contact_detach<T>(const PointsT<T>&, const PointsT<T>&, const BoxMotion<T>&,                        \
                                     const SweepOptions<T>&, MotionGrad<T>*, PointsT<T>*, PointsT<T>*, T);             \
  template T mean_k_smallest<T>(std::span<const T>, int64_t, std::vector<int32_t>*, T*, KSmallestWork<T>*);            \
  template void mean_k_smallest_backward<T>(std::span<const int32_t>, T, std::span<T>);

UKMD_PENETRATION_INSTANTIATE(float)
UKMD_PENETRATION_INSTANTIATE(double)
#undef UKMD_PENETRATION_INSTANTIATE

}  // namespace ukmd
