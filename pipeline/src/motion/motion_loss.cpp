// GCC 12 reports -Wmaybe-uninitialized and -Wuninitialized inside its own AVX-512 intrinsics
// where Eigen's packets are inlined here (the _mm512_undefined_* pass-through operands, GCC bug
// 105593); it must be silenced before immintrin.h is first read, as in engine/src/chamfer.cpp.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include "motion_loss_impl.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <type_traits>

#include "ukmd/engine/check.h"

namespace ukmd::pipeline::detail {

namespace {

template <class T>
using D = Dual<T, kNP>;
template <class T>
using Lanes = std::array<T, kNP>;

template <class T>
V3<T> v3(const Vec3f& v) {
  return {{T(v[0]), T(v[1]), T(v[2])}};
}
template <class T>
V3<T> row(const Pts<T>& P, Eigen::Index i) {
  return {{P(i, 0), P(i, 1), P(i, 2)}};
}
template <class T, int N = kNP>
M3<Dual<T, N>> lift(const M3<T>& a) {
  M3<Dual<T, N>> r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = Dual<T, N>(a(i, j));
  return r;
}
template <class T, int N = kNP>
V3<Dual<T, N>> lift(const V3<T>& a) {
  return {{Dual<T, N>(a[0]), Dual<T, N>(a[1]), Dual<T, N>(a[2])}};
}
template <class T, int N>
M3<T> value(const M3<Dual<T, N>>& a) {
  M3<T> r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = a(i, j).v;
  return r;
}
template <class T, int N>
V3<T> value(const V3<Dual<T, N>>& a) {
  return {{a[0].v, a[1].v, a[2].v}};
}
template <class T>
M3<T> zero_m3() {
  M3<T> r;
  for (auto& rr : r.m)
    for (auto& x : rr) x = T(0);
  return r;
}

// lanes += coef * sum_rs gQ_rs dQ_rs / dparams (+ the same for a vector)
template <class T, size_t L, int N>
void push(std::array<T, L>& g, const M3<Dual<T, N>>& Q, const M3<T>& gQ, T coef) {
  static_assert(L == size_t(N), "one lane per partial");
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      const T s = coef * gQ(r, c);
      if (s == T(0)) continue;
      for (int k = 0; k < N; ++k) g[k] += s * Q(r, c).d[k];
    }
}
template <class T, size_t L, int N>
void push(std::array<T, L>& g, const V3<Dual<T, N>>& o, const V3<T>& go, T coef) {
  static_assert(L == size_t(N), "one lane per partial");
  for (int r = 0; r < 3; ++r) {
    const T s = coef * go[r];
    if (s == T(0)) continue;
    for (int k = 0; k < N; ++k) g[k] += s * o[r].d[k];
  }
}
template <class T>
void push(Lanes<T>& g, const D<T>& x, T coef) {
  for (int k = 0; k < kNP; ++k) g[k] += coef * x.d[k];
}

// Box scale of §4.4: s_a = (2 z_a + d_min + d_max) / (2 z_a) with d = clamp(z_a p, lo z_a,
// hi z_a), i.e. s_a = 1 + (clamp(p_min) + clamp(p_max)) / 2 for z_a > 0.
template <class T>
V3<D<T>> box_scale(const D<T>* p, const MotionWeights& w) {
  V3<D<T>> s;
  for (int a = 0; a < 3; ++a)
    s[a] = (clamp(p[2 * a], T(w.deform_lo), T(w.deform_hi)) + clamp(p[2 * a + 1], T(w.deform_lo), T(w.deform_hi))) *
               T(0.5) +
           T(1);
  return s;
}

// R diag(s) R^T
template <class T>
M3<D<T>> scaled_frame(const M3<D<T>>& R, const V3<D<T>>& s) {
  M3<D<T>> r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      r(i, j) = R(i, 0) * s[0] * R(j, 0) + R(i, 1) * s[1] * R(j, 1) + R(i, 2) * s[2] * R(j, 2);
  return r;
}

template <class T>
inline T sgn(T x) {
  return x > 0 ? T(1) : (x < 0 ? T(-1) : T(0));
}

// sum_x pen(Q x - o)^2 over the source's base points (the engine kernel, u = A x + b with
// A = Q, b = -o); gQ += dS/dQ, go += dS/do.
template <class T>
T collision_sum(const SourceData<T>& s, const M3<T>& Q, const V3<T>& o, const V3<T>& z, T margin, M3<T>* gQ,
                V3<T>* go) {
  Mat3T<T> A;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) A(r, c) = Q(r, c);
  BoxPoseGrad<T> g;
  const T sum =
      box_penetration<T>(s.bsx.data(), s.bsy.data(), s.bsz.data(), int64_t(s.bsx.size()), A,
                         Vec3T<T>(-o[0], -o[1], -o[2]), Vec3T<T>(z[0], z[1], z[2]), margin, gQ ? &g : nullptr);
  if (gQ)
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) (*gQ)(r, c) += g.dA(r, c);
      (*go)[r] -= g.db(r);
    }
  return sum;
}

// out^2(u) = sum_a relu(|u_a| - z_a)^2 (squared distance to the box, 0 inside)
template <class T>
inline T outside_sq(const V3<T>& u, const V3<T>& z) {
  T s = 0;
  for (int a = 0; a < 3; ++a) {
    const T e = std::abs(u[a]) - z[a];
    if (e > 0) s += e * e;
  }
  return s;
}

}  // namespace

template <class T>
BoxT<T> to_box(const Box& b) {
  BoxT<T> r;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r.R(i, j) = T(b.R(i, j));
    r.c[i] = T(b.c[i]), r.z[i] = T(b.z[i]);
  }
  return r;
}

template <class T>
static Pts<T> gather(const Points& P, const std::vector<int32_t>* sub) {
  if (!sub) return P.template cast<T>();
  Pts<T> r(static_cast<Eigen::Index>(sub->size()), 3);
  for (size_t i = 0; i < sub->size(); ++i) r.row(static_cast<Eigen::Index>(i)) = P.row((*sub)[i]).template cast<T>();
  return r;
}

template <class T>
static V3<T> mean_of(const Pts<T>& P) {
  V3<T> m{{0, 0, 0}};
  if (P.rows() == 0) return m;
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    for (int a = 0; a < 3; ++a) m[a] += P(i, a);
  for (int a = 0; a < 3; ++a) m[a] /= T(P.rows());
  return m;
}

template <class T>
void SourceData<T>::build(const MotionJoint& j, const MotionConfig& cfg, const std::vector<int32_t>* msub,
                          const std::vector<int32_t>* bsub) {
  UKMD_CHECK(j.moving.rows() > 0, "[pipeline] motion: source has an empty moving cloud");
  ms = gather<T>(j.moving, msub);
  bs = gather<T>(j.base, bsub);
  has_base = bs.rows() > 0;
  mean_ms = mean_of(ms), mean_bs = mean_of(bs);
  mbox = to_box<T>(j.moving_box), bbox = to_box<T>(j.base_box);
  UKMD_CHECK_EQ(j.contact_moving.size(), j.contact_base.size(), "[pipeline] motion: contact lists");
  cm.resize(static_cast<Eigen::Index>(j.contact_moving.size()), 3);
  cb.resize(static_cast<Eigen::Index>(j.contact_base.size()), 3);
  for (size_t i = 0; i < j.contact_moving.size(); ++i) {
    cm.row(static_cast<Eigen::Index>(i)) = j.moving.row(j.contact_moving[i]).template cast<T>();
    cb.row(static_cast<Eigen::Index>(i)) = j.base.row(j.contact_base[i]).template cast<T>();
  }
  if constexpr (std::is_same_v<T, float>) {
    cb_ref = mean_of(cb);
    soa_cb.resize(cb.rows());
    for (Eigen::Index i = 0; i < cb.rows(); ++i)
      soa_cb.set(i, cb(i, 0) - cb_ref[0], cb(i, 1) - cb_ref[1], cb(i, 2) - cb_ref[2]);
    // a rigid motion and a box deformer keep the blocks of the rest pose's order small
    for (auto [P, S] : {std::pair{&ms, &order_ms}, std::pair{&bs, &order_bs}}) {
      S->resize(P->rows());
      for (Eigen::Index i = 0; i < P->rows(); ++i) S->set(i, (*P)(i, 0), (*P)(i, 1), (*P)(i, 2));
      S->order_by_space();
    }
  }
  bsx.resize(size_t(bs.rows())), bsy.resize(size_t(bs.rows())), bsz.resize(size_t(bs.rows()));
  for (Eigen::Index i = 0; i < bs.rows(); ++i)
    bsx[size_t(i)] = bs(i, 0), bsy[size_t(i)] = bs(i, 1), bsz[size_t(i)] = bs(i, 2);
  col_scale = has_base ? T(j.base.rows()) / T(bs.rows()) : T(1);
  col0 = 0;
  if (has_base) {  // q = 0: every path sample is the rest box
    const M3<T> Q = transpose(mbox.R);
    const V3<T> o = matvec(Q, mbox.c);
    col0 = collision_sum<T>(*this, Q, o, mbox.z, T(cfg.w.collision_margin), nullptr, nullptr) * col_scale /
           T(cfg.w.path_samples);
  }
}

template <class T>
void TargetData<T>::build(const MotionJoint& j, const std::vector<int32_t>* msub, const std::vector<int32_t>* bsub) {
  UKMD_CHECK(j.moving.rows() > 0, "[pipeline] motion: target has an empty moving cloud");
  mt = gather<T>(j.moving, msub);
  bt = gather<T>(j.base, bsub);
  inv_sigma_m = T(1) / T(j.moving_box.z.squaredNorm());
  inv_sigma_b = bt.rows() > 0 ? T(1) / T(j.base_box.z.squaredNorm()) : T(0);
  ref = mean_of(mt);
  if constexpr (std::is_same_v<T, float>) {
    auto fill = [&](const Pts<T>& P, NearestCloud& S) {
      S.resize(P.rows());
      for (Eigen::Index i = 0; i < P.rows(); ++i) S.set(i, P(i, 0) - ref[0], P(i, 1) - ref[1], P(i, 2) - ref[2]);
      S.order_by_space();  // fixed clouds: nearest() skips the blocks far from a query tile
    };
    fill(mt, soa_m);
    if (bt.rows() > 0) fill(bt, soa_b);
  }
}

template <class T>
void prepare(const SourceData<T>& s, const TargetData<T>& t, const MotionConfig& cfg, const T* sp, const T* pp,
             PairWork<T>& w) {
  using S = D<T>;
  const bool hinge = cfg.type == MotionType::kRotation;
  V3<S> a, c, l, g;
  for (int i = 0; i < 3; ++i) {
    a[i] = S::seed(sp[pidx::kAxis + i], pidx::kAxis + i);
    c[i] = S::seed(sp[pidx::kPivot + i], pidx::kPivot + i);
    l[i] = S::seed(pp[pidx::kLocal + i], kSourceParams + pidx::kLocal + i);
    g[i] = S::seed(pp[pidx::kGlobal + i], kSourceParams + pidx::kGlobal + i);
  }
  const S q = S::seed(pp[pidx::kValue], kSourceParams + pidx::kValue);
  const S phi = S::seed(pp[pidx::kPhi], kSourceParams + pidx::kPhi);
  S pm[6], pb[6];
  for (int i = 0; i < 6; ++i) {
    pm[i] = S::seed(pp[pidx::kDeformM + i], kSourceParams + pidx::kDeformM + i);
    pb[i] = S::seed(pp[pidx::kDeformB + i], kSourceParams + pidx::kDeformB + i);
  }
  const V3<S> u = scale(a, S(T(1)) / sqrt(dot(a, a)));
  // J: hinge x -> Rj (x - c) + c; slider x -> x + q u
  M3<S> Rj;
  V3<S> bj;
  if (hinge) {
    Rj = rodrigues(u, q);
    bj = sub(c, matvec(Rj, c));
  } else {
    Rj = identity<S>();
    bj = scale(u, q);
  }
  // L: hinge l; slider l projected perpendicular to u
  const V3<S> tl = hinge ? l : sub(l, scale(u, dot(l, u)));
  bj = add(bj, tl);
  // G about the centroid of [M2; B_s]
  const V3<S> mM2 = add(matvec(Rj, lift(s.mean_ms)), bj);
  V3<S> cbar = mM2;
  if (s.has_base) {
    const T nm = T(s.ms.rows()), nb = T(s.bs.rows());
    for (int i = 0; i < 3; ++i) cbar[i] = (mM2[i] * nm + S(s.mean_bs[i] * nb)) * (T(1) / (nm + nb));
  }
  const M3<S> Ry = rot_y(phi);
  const V3<S> bg = add(sub(cbar, matvec(Ry, cbar)), g);
  const M3<S> A3 = matmul(Ry, Rj);
  const V3<S> b3 = add(matvec(Ry, bj), bg);
  // Bx on the moving box carried along: centre A3 c_m + b3, frame A3 R_m
  const V3<S> cm3 = add(matvec(A3, lift(s.mbox.c)), b3);
  const M3<S> Dm = scaled_frame(matmul(A3, lift(s.mbox.R)), box_scale<T>(pm, cfg.w));
  w.Am = matmul(Dm, A3);
  w.bm = add(sub(matvec(Dm, b3), matvec(Dm, cm3)), cm3);
  if (s.has_base) {
    const V3<S> cb3 = add(matvec(Ry, lift(s.bbox.c)), bg);
    const M3<S> Db = scaled_frame(matmul(Ry, lift(s.bbox.R)), box_scale<T>(pb, cfg.w));
    w.Ab = matmul(Db, Ry);
    w.bb = add(sub(matvec(Db, bg), matvec(Db, cb3)), cb3);
  }
  auto apply = [&](const Pts<T>& X, const M3<S>& A, const V3<S>& b, Pts<T>& Y, NearestCloud& soa,
                   const NearestCloud& order) {
    const M3<T> Av = value(A);
    const V3<T> bv = value(b);
    Y.resize(X.rows(), 3);
    if constexpr (std::is_same_v<T, float>) {
      soa.resize(X.rows());
      if (soa.index != order.index) soa.index = order.index, soa.slot = order.slot;  // another source
    }
    for (Eigen::Index i = 0; i < X.rows(); ++i) {
      for (int r = 0; r < 3; ++r) Y(i, r) = Av(r, 0) * X(i, 0) + Av(r, 1) * X(i, 1) + Av(r, 2) * X(i, 2) + bv[r];
      if constexpr (std::is_same_v<T, float>) soa.set(i, Y(i, 0) - t.ref[0], Y(i, 1) - t.ref[1], Y(i, 2) - t.ref[2]);
    }
  };
  apply(s.ms, w.Am, w.bm, w.m4, w.soa_m4, s.order_ms);
  if (s.has_base) apply(s.bs, w.Ab, w.bb, w.b4, w.soa_b4, s.order_bs);
}

template <class T>
void nearest(const SourceData<T>& s, const TargetData<T>& t, PairWork<T>& w, int dir) {
  const bool base = dir >= 2;
  if (base && (!s.has_base || t.bt.rows() == 0)) return;
  const bool fwd = (dir % 2) == 0;
  const Pts<T>& X = base ? w.b4 : w.m4;
  const Pts<T>& Y = base ? t.bt : t.mt;
  const Pts<T>& Q = fwd ? X : Y;
  const Pts<T>& R = fwd ? Y : X;
  auto& idx = w.nn[dir];
  idx.resize(static_cast<size_t>(Q.rows()));
  if constexpr (std::is_same_v<T, float>) {
    const NearestCloud& SX = base ? w.soa_b4 : w.soa_m4;
    const NearestCloud& SY = base ? t.soa_b : t.soa_m;
    ukmd::nearest(fwd ? SX : SY, fwd ? SY : SX, idx.data());
  } else {  // exact brute force (the double path of the gradient checks)
    for (Eigen::Index i = 0; i < Q.rows(); ++i) {
      T best = std::numeric_limits<T>::infinity();
      int32_t arg = 0;
      for (Eigen::Index j = 0; j < R.rows(); ++j) {
        const T d = (Q.row(i) - R.row(j)).squaredNorm();
        if (d < best) best = d, arg = static_cast<int32_t>(j);
      }
      idx[static_cast<size_t>(i)] = arg;
    }
  }
}

namespace {

// One pair's loss as its terms are added: the value, its gradient lanes (source then pair
// parameters) and the record of each term.
template <class T>
struct LossSum {
  bool grad = false;
  T total = 0;
  Lanes<T> lanes{};
  LossTerms terms;
  // A scalar penalty computed as a dual: its value goes into `slot` and the total.
  void take(const D<T>& term, double& slot) {
    slot = double(term.v);
    total += term.v;
    if (grad) push(lanes, term, T(1));
  }
};

// The parameters the penalties differentiate, as duals: the source's pivot c, the pair's
// local translation l and motion value q (the path terms seed their own, PathDuals).
template <class T>
struct PairDuals {
  V3<D<T>> c, l;
  D<T> q;
};

// Three consecutive parameters p[at..at+2] as duals seeded in lanes lane..lane+2.
template <int N, class T>
V3<Dual<T, N>> seed3(const T* p, int at, int lane) {
  return {
      {Dual<T, N>::seed(p[at], lane), Dual<T, N>::seed(p[at + 1], lane + 1), Dual<T, N>::seed(p[at + 2], lane + 2)}};
}

template <class T>
PairDuals<T> seed_duals(const T* sp, const T* pp) {
  return {seed3<kNP>(sp, pidx::kPivot, pidx::kPivot), seed3<kNP>(pp, pidx::kLocal, kSourceParams + pidx::kLocal),
          D<T>::seed(pp[pidx::kValue], kSourceParams + pidx::kValue)};
}

// Reconstruction: CD(M4, M_t)/sigma_m (+ the same for the bases), chained through the affine
// maps X4 = A P + b of prepare().
template <class T>
void reconstruction_term(const SourceData<T>& s, const TargetData<T>& t, const PairWork<T>& w, LossSum<T>& acc) {
  auto chamfer = [&](const Pts<T>& P, const Pts<T>& X, const Pts<T>& Y, const std::vector<int32_t>& f,
                     const std::vector<int32_t>& b, T inv_sigma, const M3<D<T>>& A, const V3<D<T>>& bvec) {
    M3<T> gA = zero_m3<T>();
    V3<T> gb{{0, 0, 0}};
    const T v = chamfer_affine<T>(P.data(), X.data(), X.rows(), Y.data(), Y.rows(), f.data(), b.data(), inv_sigma,
                                  acc.grad ? &gA.m[0][0] : nullptr, acc.grad ? gb.x : nullptr);
    if (acc.grad) push(acc.lanes, A, gA, T(1)), push(acc.lanes, bvec, gb, T(1));
    return v;
  };
  T rec = chamfer(s.ms, w.m4, t.mt, w.nn[0], w.nn[1], t.inv_sigma_m, w.Am, w.bm);
  if (s.has_base && t.bt.rows() > 0) rec += chamfer(s.bs, w.b4, t.bt, w.nn[2], w.nn[3], t.inv_sigma_b, w.Ab, w.bb);
  acc.total = rec;
  acc.terms.rec = double(rec);
}

// w relu(tau - |q|): a pair must move.
template <class T>
D<T> small_motion_term(const PairDuals<T>& x, const MotionWeights& W) {
  return relu(D<T>(T(W.small_tau)) - abs(x.q)) * T(W.small);
}

// w |l| (gradient 0 at l = 0, as torch's norm).
template <class T>
D<T> local_align_term(const PairDuals<T>& x, const MotionWeights& W) {
  const D<T> n2 = dot(x.l, x.l);
  return n2.v > 0 ? sqrt(n2) * T(W.local) : D<T>(T(0));
}

// w (mean_6 |p_m| + mean_6 |p_b|) over the box deformations.
template <class T>
D<T> deform_term(const T* pp, const MotionWeights& W) {
  D<T> sm(T(0));
  for (int i = 0; i < 6; ++i) {
    sm = sm + abs(D<T>::seed(pp[pidx::kDeformM + i], kSourceParams + pidx::kDeformM + i));
    sm = sm + abs(D<T>::seed(pp[pidx::kDeformB + i], kSourceParams + pidx::kDeformB + i));
  }
  return sm * T(W.deform / 6.0);
}

// w out^2(c, B^m_s) / n: the pivot inside the moving box (a rotation about c keeps it).
template <class T>
D<T> center_detach_term(const SourceData<T>& s, const PairDuals<T>& x, const MotionWeights& W) {
  const V3<D<T>> uc = matvec(transpose(lift(s.mbox.R)), sub(x.c, lift(s.mbox.c)));
  D<T> o2(T(0));
  for (int k = 0; k < 3; ++k) {
    const D<T> e = relu(abs(uc[k]) - D<T>(s.mbox.z[k]));
    o2 = o2 + e * e;
  }
  return o2 * (T(W.center_detach) * (T(1) / T(W.path_samples)));
}

// The path terms read only the axis a, the pivot c and the value q: lanes 0..6 of the 26, so
// they carry 7 partials, not 26 (the others are exactly 0 there), and add them into lanes 0..6.
inline constexpr int kPathParams = kSourceParams + 1;
static_assert(pidx::kAxis == 0 && pidx::kPivot == 3 && pidx::kValue == 0, "path lanes: a, c, then q");
template <class T>
using PD = Dual<T, kPathParams>;

template <class T>
struct PathDuals {
  V3<PD<T>> a, c;
  PD<T> q;
};

template <class T>
PathDuals<T> seed_path_duals(const T* sp, const T* pp) {
  return {seed3<kPathParams>(sp, pidx::kAxis, pidx::kAxis), seed3<kPathParams>(sp, pidx::kPivot, pidx::kPivot),
          PD<T>::seed(pp[pidx::kValue], kSourceParams + pidx::kValue)};
}

// The moving box at path sample f: local coordinates u_x = Q x - o, and (hinge) the rotation.
template <class T>
struct PathBox {
  M3<PD<T>> Q, Ri;
  V3<PD<T>> o;
  M3<T> Qv;  // values of Q and o
  V3<T> ov;
};

// RmT: the moving box's R^T, the same at every sample.
template <class T>
PathBox<T> path_box(const SourceData<T>& s, const M3<T>& RmT, bool hinge, const V3<PD<T>>& u, const PathDuals<T>& x,
                    T f) {
  constexpr int N = kPathParams;
  PathBox<T> b;
  if (hinge) {
    b.Ri = rodrigues(u, x.q * f);
    b.Q = matmul(lift<T, N>(RmT), transpose(b.Ri));
    const V3<PD<T>> ci = add(matvec(b.Ri, sub(lift<T, N>(s.mbox.c), x.c)), x.c);
    b.o = matvec(b.Q, ci);
  } else {
    b.Q = lift<T, N>(RmT);
    b.o = matvec(b.Q, add(lift<T, N>(s.mbox.c), scale(u, x.q * f)));
  }
  b.Qv = value(b.Q);
  b.ov = value(b.o);
  return b;
}

// Sums over the path samples of the collision and detachment terms, with their lanes.
template <class T>
struct PathSum {
  using PL = std::array<T, kPathParams>;
  T col = 0, det = 0;
  PL col_l{}, det_l{};
};

// Collision at one sample: the squared penetrations of the base points into the moving box.
template <class T>
void collision_step(const SourceData<T>& s, const MotionWeights& W, const PathBox<T>& b, bool grad, PathSum<T>& p) {
  M3<T> gQ = zero_m3<T>();
  V3<T> go{{0, 0, 0}};
  p.col += collision_sum<T>(s, b.Qv, b.ov, s.mbox.z, T(W.collision_margin), grad ? &gQ : nullptr, &go);
  if (grad) push(p.col_l, b.Q, gQ, T(1)), push(p.col_l, b.o, go, T(1));
}

// The distance of each moved contact w.mp[m] to its nearest base contact (index into w.carg).
template <class T>
void contact_distances(const SourceData<T>& s, PairWork<T>& w) {
  const std::vector<V3<T>>& mp = w.mp;
  w.cand.resize(mp.size());
  w.carg.resize(mp.size());
  if constexpr (std::is_same_v<T, float>) {  // SIMD nearest contact
    w.soa_cm.resize(s.cm.rows());
    for (Eigen::Index m = 0; m < s.cm.rows(); ++m)
      w.soa_cm.set(m, mp[m][0] - s.cb_ref[0], mp[m][1] - s.cb_ref[1], mp[m][2] - s.cb_ref[2]);
    ukmd::nearest(w.soa_cm, s.soa_cb, w.carg.data());
    for (Eigen::Index m = 0; m < s.cm.rows(); ++m) {
      const V3<T> d = sub(mp[m], row(s.cb, w.carg[m]));
      w.cand[m] = std::sqrt(dot(d, d));
    }
  } else {
    for (Eigen::Index m = 0; m < s.cm.rows(); ++m) {
      T best = std::numeric_limits<T>::infinity();
      w.carg[m] = 0;
      for (Eigen::Index b = 0; b < s.cb.rows(); ++b) {
        const T dx = mp[m][0] - s.cb(b, 0), dy = mp[m][1] - s.cb(b, 1), dz = mp[m][2] - s.cb(b, 2);
        const T d = dx * dx + dy * dy + dz * dz;
        if (d < best) best = d, w.carg[m] = static_cast<int32_t>(b);
      }
      w.cand[m] = std::sqrt(best);
    }
  }
}

// Hinge detachment at sample i: relu(sum of the k smallest min_b |m' - b| - k r),
// m' = Ri (m - c) + c over the moving contacts.
template <class T>
void hinge_detach_step(const SourceData<T>& s, const MotionWeights& W, PairWork<T>& w, const PathBox<T>& b,
                       const V3<PD<T>>& c, int i, bool grad, PathSum<T>& p) {
  const M3<T> Rv = value(b.Ri);
  const V3<T> cv = value(c);
  w.mp.resize(static_cast<size_t>(s.cm.rows()));
  for (Eigen::Index m = 0; m < s.cm.rows(); ++m) w.mp[m] = add(matvec(Rv, sub(row(s.cm, m), cv)), cv);
  contact_distances(s, w);
  const T sum = mean_k_smallest<T>(w.cand, W.contact_k, &w.sel, &w.det_bound[size_t(i - 1)], &w.ksel) * T(w.sel.size());
  const T val = sum - T(W.contact_r * W.contact_k);
  if (!(val > 0)) return;
  p.det += val;
  if (!grad) return;
  // d|m' - b|/dm' = (m' - b)/|m' - b|; m' = Ri m + (c - Ri c)
  M3<T> gR = zero_m3<T>();
  V3<T> gt{{0, 0, 0}};
  for (const int32_t m : w.sel) {
    const T dist = w.cand[size_t(m)];
    if (!(dist > 0)) continue;
    const V3<T> gm = scale(sub(w.mp[m], row(s.cb, w.carg[m])), T(1) / dist);
    const V3<T> rel = row(s.cm, m);
    for (int r = 0; r < 3; ++r)
      for (int cc = 0; cc < 3; ++cc) gR(r, cc) += gm[r] * rel[cc];
    for (int r = 0; r < 3; ++r) gt[r] += gm[r];
  }
  // m' = Ri (m - c) + c: dm'/dRi via gR, dm'/dc = I - Ri
  push(p.det_l, b.Ri, gR, T(1));
  push(p.det_l, c, gt, T(1));
  V3<PD<T>> Rc = matvec(b.Ri, c);
  push(p.det_l, Rc, gt, T(-1));
}

// Slider detachment at sample i: the mean of the k smallest out^2 of the base points to the
// moving box.
template <class T>
void slider_detach_step(const SourceData<T>& s, const MotionWeights& W, PairWork<T>& w, const PathBox<T>& b, int i,
                        bool grad, PathSum<T>& p) {
  w.cand.resize(size_t(s.bs.rows()));
  for (Eigen::Index x = 0; x < s.bs.rows(); ++x)
    w.cand[size_t(x)] = outside_sq(sub(matvec(b.Qv, row(s.bs, x)), b.ov), s.mbox.z);
  const T mean = mean_k_smallest<T>(w.cand, W.box_detach_k, &w.sel, &w.det_bound[size_t(i - 1)], &w.ksel);
  const int k = static_cast<int>(w.sel.size());
  M3<T> gQ = zero_m3<T>();
  V3<T> go{{0, 0, 0}};
  for (const int32_t x : w.sel) {
    if (!grad || w.cand[size_t(x)] == T(0)) continue;
    const V3<T> xv = row(s.bs, x);
    const V3<T> ux = sub(matvec(b.Qv, xv), b.ov);
    for (int ax = 0; ax < 3; ++ax) {
      const T ex = std::abs(ux[ax]) - s.mbox.z[ax];
      if (!(ex > 0)) continue;
      const T gu = T(2) * ex * sgn(ux[ax]) / T(k);
      for (int cc = 0; cc < 3; ++cc) gQ(ax, cc) += gu * xv[cc];
      go[ax] -= gu;
    }
  }
  p.det += mean;
  if (grad) push(p.det_l, b.Q, gQ, T(1)), push(p.det_l, b.o, go, T(1));
}

// Path terms: samples f = i/n, i = 1..n-1, of the joint motion applied to the source's moving
// box and contacts; world frame, no alignment or deformation. Collision relative to the rest
// pose, detachment as is.
template <class T>
void path_terms(const SourceData<T>& s, const MotionConfig& cfg, PairWork<T>& w, const T* sp, const T* pp,
                LossSum<T>& acc) {
  const bool hinge = cfg.type == MotionType::kRotation;
  const bool want_col = cfg.terms.collision && s.has_base;
  const bool want_det = cfg.terms.detach && s.has_base && (!hinge || s.cm.rows() > 0);
  if (!want_col && !want_det) return;
  const MotionWeights& W = cfg.w;
  const PathDuals<T> x = seed_path_duals(sp, pp);
  const T inv_n = T(1) / T(W.path_samples);
  const V3<PD<T>> u = scale(x.a, PD<T>(T(1)) / sqrt(dot(x.a, x.a)));
  const int nsteps = W.path_samples - 1;
  const M3<T> RmT = transpose(s.mbox.R);
  PathSum<T> p;
  w.det_bound.resize(size_t(nsteps), std::numeric_limits<T>::infinity());
  for (int i = 1; i <= nsteps; ++i) {
    const PathBox<T> b = path_box(s, RmT, hinge, u, x, T(i) * inv_n);
    if (want_col) collision_step(s, W, b, acc.grad, p);
    if (want_det && hinge) hinge_detach_step(s, W, w, b, x.c, i, acc.grad, p);
    if (want_det && !hinge) slider_detach_step(s, W, w, b, i, acc.grad, p);
  }
  if (want_col) {
    // (1/n) mean_i sum_x pen^2, relative to the rest pose
    const T cs = s.col_scale * inv_n / T(nsteps);
    const T cval = p.col * cs;
    if (cval - s.col0 > 0) {
      acc.terms.collision = double(T(W.collision) * (cval - s.col0));
      acc.total += T(W.collision) * (cval - s.col0);
      if (acc.grad)
        for (int k = 0; k < kPathParams; ++k) acc.lanes[k] += T(W.collision) * cs * p.col_l[k];
    }
  }
  if (want_det) {
    const T ds = T(W.detach) * inv_n / T(nsteps);
    acc.terms.detach = double(p.det * ds);
    acc.total += p.det * ds;
    if (acc.grad)
      for (int k = 0; k < kPathParams; ++k) acc.lanes[k] += ds * p.det_l[k];
  }
}

}  // namespace

template <class T>
T finish(const SourceData<T>& s, const TargetData<T>& t, const MotionConfig& cfg, const T* sp, const T* pp,
         PairWork<T>& w, T weight, T* g_src, T* g_pair, LossTerms* terms) {
  const MotionWeights& W = cfg.w;
  LossSum<T> acc;
  acc.grad = g_src || g_pair;
  reconstruction_term(s, t, w, acc);
  const PairDuals<T> x = seed_duals(sp, pp);
  if (cfg.terms.small_motion) acc.take(small_motion_term(x, W), acc.terms.small);
  if (cfg.terms.local_align) acc.take(local_align_term(x, W), acc.terms.local);
  if (cfg.terms.deform) acc.take(deform_term(pp, W), acc.terms.deform);
  if (cfg.type == MotionType::kRotation && cfg.terms.center_detach)
    acc.take(center_detach_term(s, x, W), acc.terms.center_detach);
  path_terms(s, cfg, w, sp, pp, acc);
  if (g_src)
    for (int k = 0; k < kSourceParams; ++k) g_src[k] += weight * acc.lanes[k];
  if (g_pair)
    for (int k = 0; k < kPairParams; ++k) g_pair[k] += weight * acc.lanes[kSourceParams + k];
  if (terms) *terms = acc.terms;
  return acc.total;
}

#define UKMD_MOTION_INST(T)                                                                                     \
  template struct SourceData<T>;                                                                                \
  template struct TargetData<T>;                                                                                \
  template BoxT<T> to_box<T>(const Box&);                                                                       \
  template void prepare<T>(const SourceData<T>&, const TargetData<T>&, const MotionConfig&, const T*, const T*, \
                           PairWork<T>&);                                                                       \
  template void nearest<T>(const SourceData<T>&, const TargetData<T>&, PairWork<T>&, int);                      \
  template T finish<T>(const SourceData<T>&, const TargetData<T>&, const MotionConfig&, const T*, const T*,     \
                       PairWork<T>&, T, T*, T*, LossTerms*);
UKMD_MOTION_INST(float)
UKMD_MOTION_INST(double)
#undef UKMD_MOTION_INST

}  // namespace ukmd::pipeline::detail

namespace ukmd::pipeline {

template <class T>
T motion_pair_loss(const MotionJoint& source, const MotionJoint& target, const MotionConfig& cfg, const T* src_params,
                   const T* pair_params, T* g_src, T* g_pair, LossTerms* terms) {
  detail::SourceData<T> s;
  detail::TargetData<T> t;
  detail::PairWork<T> w;
  s.build(source, cfg, nullptr, nullptr);
  t.build(target, nullptr, nullptr);
  detail::prepare(s, t, cfg, src_params, pair_params, w);
  for (int d = 0; d < 4; ++d) detail::nearest(s, t, w, d);
  return detail::finish(s, t, cfg, src_params, pair_params, w, T(1), g_src, g_pair, terms);
}

template float motion_pair_loss<float>(const MotionJoint&, const MotionJoint&, const MotionConfig&, const float*,
                                       const float*, float*, float*, LossTerms*);
template double motion_pair_loss<double>(const MotionJoint&, const MotionJoint&, const MotionConfig&, const double*,
                                         const double*, double*, double*, LossTerms*);

}  // namespace ukmd::pipeline
