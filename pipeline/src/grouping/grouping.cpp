// §3 rigid pairwise alignment and clustering (grouping.h).
#include "ukmd/pipeline/grouping/grouping.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <stdexcept>
#include <type_traits>

#include "ukmd/engine/adam_kernel.h"
#include "ukmd/engine/chamfer.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::pipeline {

namespace {

template <class T>
using M3 = Eigen::Matrix<T, 3, 3>;
template <class T>
using V3 = Eigen::Matrix<T, 3, 1>;

// R(q) for a unit quaternion (w, x, y, z).
template <class T>
M3<T> quat_matrix(T w, T x, T y, T z) {
  M3<T> R;
  R << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y), 2 * (x * y + w * z), 1 - 2 * (x * x + z * z),
      2 * (y * z - w * x), 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return R;
}

// Nearest neighbours both ways: float through the engine kernel on ws (the pairs run in
// parallel already: one pair on this thread), double by brute force.
template <class T>
T nearest(const PointsT<T>& X, const PointsT<T>& Y, std::vector<int32_t>& x_nn, std::vector<int32_t>& y_nn,
          NearestCloud ws[2]) {
  if constexpr (std::is_same_v<T, float>) {
    return chamfer_pair(X, Y, x_nn, y_nn, ws);
  } else {
    return chamfer_reference<T>(X, Y, &x_nn, &y_nn);
  }
}

}  // namespace

template <class T>
T rigid_align_loss(const std::array<T, kRigidParams>& x, const RigidPair<T>& pair, std::array<T, kRigidParams>* grad,
                   RigidWork* work) {
  const PointsT<T>& Ms = *pair.Ms;
  const PointsT<T>& Bs = *pair.Bs;
  const Eigen::Index nm = Ms.rows(), nb = Bs.rows();
  const V3<T> u(x[0], x[1], x[2]), v(x[7], x[8], x[9]);
  const T qn = std::sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6]);
  const T qw = x[3] / qn, qx = x[4] / qn, qy = x[5] / qn, qz = x[6] / qn;
  const M3<T> R = quat_matrix(qw, qx, qy, qz);
  const T cp = std::cos(x[10]), sp = std::sin(x[10]);
  M3<T> Ry;
  Ry << cp, 0, sp, 0, 1, 0, -sp, 0, cp;

  const V3<T> mbar = Ms.colwise().mean().transpose();
  const V3<T> bbar = Bs.colwise().mean().transpose();
  const PointsT<T> Mc = Ms.rowwise() - mbar.transpose();  // M_s - mean M_s
  // mean M' = mean M_s + u exactly (the rotated centred cloud has zero mean)
  const V3<T> cbar = (T(nm) * (mbar + u) + T(nb) * bbar) / T(nm + nb);
  // M'' = Ry (R Mc + mbar + u - cbar) + cbar + v, rows: Mc R^T Ry^T + ...
  const M3<T> RyR = Ry * R;
  const V3<T> mshift = Ry * (mbar + u - cbar) + cbar + v;
  const V3<T> bshift = -Ry * cbar + cbar + v;
  PointsT<T> M2(nm, 3), B2(nb, 3);
  for (Eigen::Index i = 0; i < nm; ++i) M2.row(i) = (RyR * Mc.row(i).transpose() + mshift).transpose();
  for (Eigen::Index i = 0; i < nb; ++i) B2.row(i) = (Ry * Bs.row(i).transpose() + bshift).transpose();

  std::vector<int32_t> mx, my, bx, by;
  RigidWork local;
  RigidWork& kept = work ? *work : local;
  const T cdm = nearest<T>(M2, *pair.Mt, mx, my, kept.moving);
  const T cdb = nearest<T>(B2, *pair.Bt, bx, by, kept.base);
  if (work && !work->ordered) {  // once: an order made at every step would cost more than it saves
    for (NearestCloud* c : {&work->moving[0], &work->moving[1], &work->base[0], &work->base[1]}) c->order_by_space();
    work->ordered = true;
  }
  const T loss = pair.wm * cdm + pair.wb * cdb;
  if (!grad) return loss;

  // M'' = RyR Mc + mshift and B'' = Ry Bs + bshift are affine: the kernel gives
  // GMc = sum_i G_i Mc_i^T, GXb = sum_i G_i B_i^T and the summed gradients sM, sB.
  Eigen::Matrix<T, 3, 3, Eigen::RowMajor> GMc = M3<T>::Zero(), GXb = M3<T>::Zero();
  V3<T> sM = V3<T>::Zero(), sB = V3<T>::Zero();
  chamfer_affine<T>(Mc.data(), M2.data(), nm, pair.Mt->data(), pair.Mt->rows(), mx.data(), my.data(), pair.wm,
                    GMc.data(), sM.data());
  chamfer_affine<T>(Bs.data(), B2.data(), nb, pair.Bt->data(), pair.Bt->rows(), bx.data(), by.data(), pair.wb,
                    GXb.data(), sB.data());
  const V3<T> S = sM + sB;
  std::array<T, kRigidParams>& g = *grad;
  // v: X'' = ... + v
  for (int a = 0; a < 3; ++a) g[7 + a] = S[a];
  // phi: dX''_i/dphi = dRy (X_i - cbar)
  M3<T> dRy;
  dRy << -sp, 0, cp, 0, 0, 0, -cp, 0, -sp;
  // X_i - cbar for moving rows = R Mc_i + mbar + u - cbar; for base rows = B_i - cbar
  // sum_i G_i . dRy (X_i - cbar) = trace(dRy^T * sum_i G_i (X_i - cbar)^T)
  M3<T> GXm = GMc * R.transpose();  // sum G_i (R Mc_i)^T
  GXm += sM * (mbar + u - cbar).transpose();
  GXb -= sB * cbar.transpose();
  g[10] = (dRy.cwiseProduct(GXm + GXb)).sum();
  // u: through M' directly (Ry^T G_i summed over moving rows) and through cbar
  // (dX''/dcbar = I - Ry for every row, dcbar/du = nm / n).
  const V3<T> du = Ry.transpose() * sM + (T(nm) / T(nm + nb)) * (S - Ry.transpose() * S);
  for (int a = 0; a < 3; ++a) g[a] = du[a];
  // q: dl/dR = sum_i (Ry^T G_i) Mc_i^T, then R(q_hat) and q_hat = q / |q|.
  const M3<T> dR = Ry.transpose() * GMc;
  const T w = qw, X = qx, Y = qy, Z = qz;
  // dR_ab / d(w, x, y, z), row-major over (a, b)
  const T J[9][4] = {{0, 0, -4 * Y, -4 * Z},         {-2 * Z, 2 * Y, 2 * X, -2 * w}, {2 * Y, 2 * Z, 2 * w, 2 * X},
                     {2 * Z, 2 * Y, 2 * X, 2 * w},   {0, -4 * X, 0, -4 * Z},         {-2 * X, -2 * w, 2 * Z, 2 * Y},
                     {-2 * Y, 2 * Z, -2 * w, 2 * X}, {2 * X, 2 * w, 2 * Z, 2 * Y},   {0, -4 * X, -4 * Y, 0}};
  T dqh[4] = {0, 0, 0, 0};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      for (int k = 0; k < 4; ++k) dqh[k] += dR(a, b) * J[a * 3 + b][k];
  // dq = (I - qh qh^T) dqh / |q|
  const T qh[4] = {qw, qx, qy, qz};
  const T proj = dqh[0] * qh[0] + dqh[1] * qh[1] + dqh[2] * qh[2] + dqh[3] * qh[3];
  for (int k = 0; k < 4; ++k) g[3 + k] = (dqh[k] - qh[k] * proj) / qn;
  return loss;
}

template float rigid_align_loss<float>(const std::array<float, kRigidParams>&, const RigidPair<float>&,
                                       std::array<float, kRigidParams>*, RigidWork*);
template double rigid_align_loss<double>(const std::array<double, kRigidParams>&, const RigidPair<double>&,
                                         std::array<double, kRigidParams>*, RigidWork*);

std::array<double, kRigidParams> rigid_identity() {
  std::array<double, kRigidParams> x{};
  x[3] = 1.0;
  return x;
}

double align_pair(const RigidPair<float>& pair, const GroupingConfig& cfg, int64_t* epochs) {
  std::array<double, kRigidParams> x = rigid_identity();
  double best = std::numeric_limits<double>::infinity();
  int64_t steps = 0;
  std::vector<double> hist;
  RigidWork work;  // every restart moves the same clouds
  for (int r = 0; r < cfg.restarts; ++r) {
    // q and phi re-initialised; u, v carried over [C] unless disabled.
    x[3] = 1, x[4] = x[5] = x[6] = 0;
    x[10] = r * std::numbers::pi / 2;
    if (!cfg.warm_start_translations) x[0] = x[1] = x[2] = x[7] = x[8] = x[9] = 0;
    // Adam, PyTorch defaults (beta 0.9, 0.999, eps 1e-8), fresh per restart.
    std::array<double, kRigidParams> m{}, s{}, gd;
    double last = 0;
    hist.clear();
    for (int e = 0; e < cfg.epochs; ++e) {
      std::array<float, kRigidParams> xf, gf;
      for (int k = 0; k < kRigidParams; ++k) xf[k] = static_cast<float>(x[k]);
      last = rigid_align_loss<float>(xf, pair, &gf, &work);
      ++steps;
      hist.push_back(last);
      const int w = cfg.converge_window;
      if (w > 0 && e + 1 >= std::max(cfg.min_epochs, w + 1)) {
        const double old = hist[hist.size() - 1 - size_t(w)];
        if (old - last < cfg.converge_tol * std::abs(old)) break;
      }
      std::copy(gf.begin(), gf.end(), gd.begin());
      adam_update(x.data(), m.data(), s.data(), gd.data(), kRigidParams,
                  AdamCoefficients{cfg.lr, 0.9, 0.999, 1e-8, int64_t(e) + 1});
    }
    best = std::min(best, last);
  }
  if (epochs) *epochs += steps;
  return best;
}

std::vector<std::vector<int32_t>> clusters_from_distance(std::span<const double> D, int32_t n, int k) {
  std::vector<std::vector<int32_t>> out(static_cast<size_t>(n));
  for (int32_t s = 0; s < n; ++s) {
    std::vector<int32_t> t;
    for (int32_t j = 0; j < n; ++j)
      if (j != s) t.push_back(j);
    std::stable_sort(t.begin(), t.end(), [&](int32_t a, int32_t b) {
      return D[size_t(s) * size_t(n) + size_t(a)] < D[size_t(s) * size_t(n) + size_t(b)];
    });
    if (int(t.size()) > k) t.resize(size_t(k));
    out[size_t(s)] = std::move(t);
  }
  return out;
}

std::vector<double> grouping_distances(std::span<const Joint> joints, const GroupingConfig& cfg,
                                       std::span<const int64_t> pairs, int64_t* epochs,
                                       const std::function<void(int64_t, int64_t)>& progress) {
  const int32_t n = static_cast<int32_t>(joints.size());
  if (n < 2) throw std::invalid_argument("[pipeline] grouping needs at least 2 joints");
  for (const int64_t p : pairs)
    if (p < 0 || p >= int64_t(n) * n) throw std::invalid_argument("[pipeline] grouping: pair out of range");
  std::vector<Points> M(static_cast<size_t>(n)), B(static_cast<size_t>(n));
  std::vector<float> wm(static_cast<size_t>(n)), wb(static_cast<size_t>(n));
  for (int32_t j = 0; j < n; ++j) {
    const Joint& J = joints[size_t(j)];
    // The clouds are i.i.d. surface samples, so their first rows are a uniform subset.
    M[size_t(j)] = J.mov_pc.topRows(std::min<Eigen::Index>(cfg.points, J.mov_pc.rows()));
    B[size_t(j)] = J.base_pc.topRows(std::min<Eigen::Index>(cfg.points, J.base_pc.rows()));
    wm[size_t(j)] = 1.0f / std::max(1e-12f, J.mov_box.z.squaredNorm());
    wb[size_t(j)] = 1.0f / std::max(1e-12f, J.base_box.z.squaredNorm());
  }
  const auto total = static_cast<int64_t>(pairs.size());
  std::vector<double> D(static_cast<size_t>(total), 0.0);
  const int64_t block = std::max<int64_t>(int64_t(n), 64);  // pairs per progress report
  std::vector<int64_t> steps(size_t(total), 0);
  for (int64_t b0 = 0; b0 < total; b0 += block) {
    const int64_t b1 = std::min(total, b0 + block);
    parallel_for_dynamic(b0, b1, [&](int64_t i) {
      const int64_t p = pairs[size_t(i)];
      const int32_t s = int32_t(p / n), t = int32_t(p % n);
      RigidPair<float> pair{&M[size_t(s)], &B[size_t(s)], &M[size_t(t)], &B[size_t(t)], wm[size_t(t)], wb[size_t(t)]};
      int64_t ep = 0;
      const double l = align_pair(pair, cfg, &ep);
      steps[size_t(i)] = ep;
      const Joint& a = joints[size_t(s)];
      const Joint& c = joints[size_t(t)];
      const bool mismatch = a.mov_comp_count != c.mov_comp_count || a.base_comp_count != c.base_comp_count;
      D[size_t(i)] = cfg.amplifier * (l + (mismatch ? cfg.mismatch_penalty : 0.0));
    });
    if (progress) progress(b1, total);
  }
  if (epochs) *epochs += std::accumulate(steps.begin(), steps.end(), int64_t(0));
  return D;
}

bool grouping_prunes(const GroupingConfig& cfg, int32_t n) { return cfg.candidates > 0 && n - 1 > cfg.candidates; }

std::vector<int64_t> grouping_pairs(const GroupingConfig& cfg, int32_t n) {
  std::vector<int64_t> p;
  const bool prunes = grouping_prunes(cfg, n);
  for (int64_t i = 0; i < int64_t(n) * n; ++i)
    if (!prunes || i / n != i % n) p.push_back(i);
  return p;
}

GroupingConfig coarse_grouping_config(const GroupingConfig& cfg) {
  GroupingConfig c = cfg;
  c.points = std::min(cfg.points, cfg.candidate_points);
  c.epochs = std::min(cfg.epochs, cfg.candidate_epochs);
  c.min_epochs = std::min(c.min_epochs, c.epochs);
  return c;
}

std::vector<int64_t> grouping_candidates(std::span<const int64_t> pairs, std::span<const double> coarse, int32_t n,
                                         int m) {
  if (coarse.size() != pairs.size()) throw std::invalid_argument("[pipeline] grouping: one coarse value per pair");
  // the m best of each source are its coarse "cluster" of size m
  std::vector<std::vector<int32_t>> best = clusters_from_distance(distance_matrix(n, pairs, coarse), n, std::max(m, 0));
  std::vector<int64_t> out;
  for (int32_t s = 0; s < n; ++s) {
    std::sort(best[size_t(s)].begin(), best[size_t(s)].end());
    for (int32_t t : best[size_t(s)]) out.push_back(int64_t(s) * n + t);
  }
  return out;
}

std::vector<double> distance_matrix(int32_t n, std::span<const int64_t> pairs, std::span<const double> values) {
  std::vector<double> D(size_t(n) * size_t(n), kNotAligned);
  for (size_t i = 0; i < pairs.size(); ++i) D[size_t(pairs[i])] = values[i];
  return D;
}

Grouping group_joints(int32_t n, const GroupingConfig& cfg, const PairAligner& align) {
  Grouping g;
  g.n = n;
  std::vector<int64_t> pairs = grouping_pairs(cfg, n);
  if (grouping_prunes(cfg, n))
    pairs = grouping_candidates(pairs, align(coarse_grouping_config(cfg), pairs, &g.epochs), n, cfg.candidates);
  g.distance = distance_matrix(n, pairs, align(cfg, pairs, &g.epochs));
  g.clusters = clusters_from_distance(g.distance, n, cfg.cluster_size);
  return g;
}

Grouping compute_grouping(std::span<const Joint> joints, const GroupingConfig& cfg,
                          const std::function<void(int64_t, int64_t)>& progress) {
  return group_joints(static_cast<int32_t>(joints.size()), cfg,
                      [&](const GroupingConfig& c, std::span<const int64_t> pairs, int64_t* epochs) {
                        return grouping_distances(joints, c, pairs, epochs, progress);
                      });
}

}  // namespace ukmd::pipeline
