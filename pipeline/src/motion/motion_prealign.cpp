#include "ukmd/pipeline/motion/motion_prealign.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <optional>

#include "ukmd/engine/chamfer.h"
#include "ukmd/engine/adam_kernel.h"
#include "ukmd/engine/check.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::pipeline {

namespace {

Mat3f rot_y(float phi) {
  const float c = std::cos(phi), s = std::sin(phi);
  Mat3f R;
  R << c, 0, s, 0, 1, 0, -s, 0, c;
  return R;
}

// A source cloud as the terms read it: centred on its mean and in space order; built once per
// source cloud and read by every target's and restart's term.
struct SourceCloud {
  const Points* points = nullptr;
  Vec3f ref = Vec3f::Zero();
  NearestCloud soa;
  explicit SourceCloud(const Points& s) : points(&s), ref(s.colwise().mean().transpose()) {
    soa.resize(s.rows());
    for (Eigen::Index i = 0; i < s.rows(); ++i) soa.set(i, s(i, 0) - ref[0], s(i, 1) - ref[1], s(i, 2) - ref[2]);
    soa.order_by_space();
  }
};

// CD(R_y(phi) X + v, S) / sigma and its gradient in (phi, v); S fixed. The moved X is kept in
// space order from the first evaluation on, since it only moves rigidly: the same neighbours,
// fewer target blocks scanned (chamfer.h NearestCloud::order_by_space).
struct RigidTerm {
  const Points* X = nullptr;
  const SourceCloud* src = nullptr;
  float inv_sigma = 0;
  NearestCloud Xs;
  std::vector<int32_t> nf, nb;

  void init(const Points& x, const SourceCloud& s, float sigma) { X = &x, src = &s, inv_sigma = 1.0f / sigma; }
  // value; accumulates dphi, dv
  float eval(float phi, const Vec3f& v, float& dphi, Vec3f& dv) {
    const Mat3f R = rot_y(phi);
    const NearestCloud& S = src->soa;
    const Eigen::Index n = X->rows(), m = src->points->rows();
    Xs.resize(n);  // keeps the order made at the first evaluation
    for (Eigen::Index i = 0; i < n; ++i) {
      const Vec3f p = R * X->row(i).transpose() + v - src->ref;
      Xs.set(i, p[0], p[1], p[2]);
    }
    nf.resize(n), nb.resize(m);
    nearest(Xs, S, nf.data());
    nearest(S, Xs, nb.data());
    // d/dx' |x' - s|^2 = 2 (x' - s); x' = R x + v
    Mat3f gA = Mat3f::Zero();
    Vec3f gb = Vec3f::Zero();
    double sumf = 0, sumb = 0;
    const float cf = 2.0f / float(n) * inv_sigma, cb = 2.0f / float(m) * inv_sigma;
    auto add = [&](Eigen::Index i, Eigen::Index j, float coef, double& sum) {
      const size_t a = Xs.slot_of(i), b = S.slot_of(j);
      const Vec3f d(Xs.x[a] - S.x[b], Xs.y[a] - S.y[b], Xs.z[a] - S.z[b]);
      sum += d.squaredNorm();
      const Vec3f g = coef * d;
      gA += g * X->row(i);
      gb += g;
    };
    for (Eigen::Index i = 0; i < n; ++i) add(i, nf[i], cf, sumf);
    for (Eigen::Index j = 0; j < m; ++j) add(nb[j], j, cb, sumb);
    const float c = std::cos(phi), s = std::sin(phi);
    Mat3f dR;
    dR << -s, 0, c, 0, 0, 0, -c, 0, -s;
    dphi += (gA.array() * dR.array()).sum();
    dv += gb;
    if (Xs.index.empty()) Xs.order_by_space();  // once: a no-op below its size, or when not finite
    return float((sumf / double(n) + sumb / double(m)) * inv_sigma);
  }
};

// Adam on (phi, v) for `steps` steps; the fast profile stops early on convergence.
PreAlign run_adam(std::vector<RigidTerm*> terms, float phi0, float lr, const PreAlignConfig& cfg) {
  float p[4] = {phi0, 0, 0, 0}, m[4] = {0, 0, 0, 0}, v2[4] = {0, 0, 0, 0}, g[4];
  PreAlign out;
  std::vector<float> hist;
  for (int it = 0; it < cfg.epochs; ++it) {
    float dphi = 0;
    Vec3f dv = Vec3f::Zero();
    float loss = 0;
    for (RigidTerm* t : terms) loss += t->eval(p[0], Vec3f(p[1], p[2], p[3]), dphi, dv);
    out.loss = loss;
    g[0] = dphi, g[1] = dv[0], g[2] = dv[1], g[3] = dv[2];
    adam_update(p, m, v2, g, 4, AdamCoefficients{lr, 0.9, 0.999, 1e-8, it + 1});
    out.steps = it + 1;
    hist.push_back(loss);
    if (cfg.window > 0 && it >= cfg.window) {
      const float old = hist[hist.size() - 1 - cfg.window];
      if (old - loss <= cfg.rel_tol * std::abs(old)) break;
    }
  }
  out.phi = p[0];
  out.v = Vec3f(p[1], p[2], p[3]);
  return out;
}

}  // namespace

MotionJoint apply_prealign(const MotionJoint& t, const PreAlign& p) {
  MotionJoint r = t;
  const Mat3f R = rot_y(p.phi);
  auto move = [&](Points& P) {
    for (Eigen::Index i = 0; i < P.rows(); ++i) P.row(i) = (R * P.row(i).transpose() + p.v).transpose();
  };
  move(r.moving), move(r.base);
  for (Box* b : {&r.moving_box, &r.base_box, &r.moving_ybox}) b->R = R * b->R, b->c = R * b->c + p.v;
  return r;
}

std::vector<PreAlign> prealign_targets(const MotionJoint& source, std::span<const MotionJoint* const> targets,
                                       int option, const PreAlignConfig& cfg) {
  UKMD_CHECK(option == 1 || option == 2, "[pipeline] prealign: option must be 1 or 2");
  UKMD_CHECK(source.moving.rows() > 0, "[pipeline] prealign: the source has an empty moving cloud");
  const int nt = static_cast<int>(targets.size());
  const int nr = cfg.restarts;
  const bool base1 = option == 1 && source.base.rows() > 0;
  // restarts: one slot each
  std::vector<PreAlign> rs(static_cast<size_t>(nt * nr));
  const SourceCloud moving(source.moving);
  std::optional<SourceCloud> base;  // an empty cloud has no mean
  if (source.base.rows() > 0) base.emplace(source.base);
  parallel_for_dynamic(0, int64_t(nt) * nr, [&](int64_t e) {
    const MotionJoint& t = *targets[e / nr];
    RigidTerm term;
    if (base1) term.init(t.base, *base, t.base_box.z.squaredNorm());
    else term.init(t.moving, moving, t.moving_box.z.squaredNorm());
    const float phi0 = float(e % nr) * float(std::numbers::pi) / 2.0f;
    rs[e] = run_adam({&term}, phi0, float(cfg.lr), cfg);
  });
  std::vector<PreAlign> out(static_cast<size_t>(nt));
  for (int i = 0; i < nt; ++i) {
    int best = 0;
    for (int r = 1; r < nr; ++r)
      if (rs[i * nr + r].loss < rs[i * nr + best].loss) best = r;
    out[i] = rs[i * nr + best];
    for (int r = 0; r < nr; ++r) out[i].steps += r == best ? 0 : rs[i * nr + r].steps;
  }
  if (option == 2) {
    parallel_for_dynamic(0, nt, [&](int64_t i) {
      const MotionJoint moved = apply_prealign(*targets[i], out[i]);
      RigidTerm tm, tb;
      tm.init(moved.moving, moving, moved.moving_box.z.squaredNorm());
      std::vector<RigidTerm*> terms{&tm};
      if (base && moved.base.rows() > 0) {
        tb.init(moved.base, *base, moved.base_box.z.squaredNorm());
        terms.push_back(&tb);
      }
      const PreAlign r2 = run_adam(terms, 0.0f, float(cfg.refine_lr), cfg);
      // compose: R(phi2) (R(phi1) x + v1) + v2
      PreAlign c;
      c.phi = out[i].phi + r2.phi;
      c.v = rot_y(r2.phi) * out[i].v + r2.v;
      c.loss = r2.loss;
      c.steps = out[i].steps + r2.steps;
      out[i] = c;
    });
  }
  return out;
}

std::vector<PreAlign> prealign_targets_cached(const MotionJoint& source, int32_t source_id,
                                              std::span<const MotionJoint* const> targets,
                                              std::span<const int32_t> target_ids, int option,
                                              const PreAlignConfig& cfg, PreAlignCache* cache, int64_t* steps) {
  UKMD_CHECK_EQ(targets.size(), target_ids.size(), "[pipeline] prealign: one index per target");
  if (cache && cache->entries.empty()) cache->cfg = cfg;
  if (cache && !(cache->cfg == cfg)) cache = nullptr;
  std::vector<PreAlign> out(targets.size());
  std::vector<const MotionJoint*> todo;
  std::vector<size_t> where;
  for (size_t i = 0; i < targets.size(); ++i) {
    if (cache) {
      const auto it = cache->entries.find({option, source_id, target_ids[i]});
      if (it != cache->entries.end()) {
        out[i] = it->second;
        continue;
      }
    }
    todo.push_back(targets[i]), where.push_back(i);
  }
  if (todo.empty()) return out;
  const std::vector<PreAlign> fresh = prealign_targets(source, todo, option, cfg);
  for (size_t j = 0; j < fresh.size(); ++j) {
    out[where[j]] = fresh[j];
    if (steps) *steps += fresh[j].steps;
    if (cache) cache->entries[{option, source_id, target_ids[where[j]]}] = fresh[j];
  }
  return out;
}

}  // namespace ukmd::pipeline
