// GCC 12 reports -Wmaybe-uninitialized inside its own AVX-512 intrinsics where Eigen's packets
// are inlined here (GCC bug 105593, as in motion_loss.cpp); silenced before immintrin.h is
// first read.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include "ukmd/pipeline/motion/motion.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>

#include <Eigen/Geometry>

#include "motion_loss_impl.h"
#include "ukmd/engine/adam_kernel.h"
#include "ukmd/engine/check.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/rng.h"
#include "ukmd/pipeline/motion/motion_init.h"

namespace ukmd::pipeline {

namespace {

using SourceF = detail::SourceData<float>;
using TargetF = detail::TargetData<float>;
using WorkF = detail::PairWork<float>;

// What one run reads: the source and its (pre-aligned) targets.
struct RunData {
  const SourceF* src = nullptr;
  std::vector<const TargetF*> tgts;
};

struct Run {
  int group = 0, init = -1, option = 0;
  std::vector<float> p, m, v, g;
  std::vector<char> frozen;
  int64_t step = 0;
  double loss = 0;  // last forward E_g
  std::vector<float> pair_loss;
  std::vector<LossTerms> terms;
  std::vector<double> hist;
  bool done = false;
  bool pruned = false;
  // Validation with MotionConfig::validation_pair_stop: per pair, stopped, its losses and its
  // Adam steps (a pair stopped in the coarse phase resumes in the full one with its own step
  // count, as it would alone), empty otherwise: the run stops as a whole.
  std::vector<char> pair_done;
  std::vector<std::vector<double>> pair_hist;
  std::vector<int64_t> pair_step;
  int64_t epochs_full = 0, epochs_coarse = 0;
};

// Per-thread scratch: one PairWork per target.
struct WorkPool {
  std::vector<std::vector<WorkF>> per_thread;
  std::vector<std::vector<float>> gsrc;  // per thread: k x kSourceParams
  explicit WorkPool(int k) : per_thread(std::max(1, num_threads())), gsrc(per_thread.size()) {
    for (auto& w : per_thread) w.resize(static_cast<size_t>(k));
    for (auto& g : gsrc) g.resize(static_cast<size_t>(k) * kSourceParams);
  }
};

// Forward + backward at the current parameters, then one Adam step, on the calling thread
// (an epoch of one run is ~0.1 ms of work: splitting it over threads costs more in forks and
// barriers than it saves, so parallelism is over runs only).
void epoch(Run& r, const RunData& d, const MotionConfig& cfg, std::vector<WorkF>& work, std::vector<float>& gsrc) {
  const int k = static_cast<int>(d.tgts.size());
  const float* sp = r.p.data();
  std::fill(r.g.begin(), r.g.end(), 0.0f);
  std::fill(gsrc.begin(), gsrc.end(), 0.0f);
  const float wgt = 1.0f / float(k);
  std::vector<int> live;  // pairs still optimised (all but the stopped ones)
  for (int i = 0; i < k; ++i)
    if (r.pair_done.empty() || !r.pair_done[i]) live.push_back(i);
  auto pp = [&](int i) { return r.p.data() + kSourceParams + i * kPairParams; };
  for (int i : live) detail::prepare(*d.src, *d.tgts[i], cfg, sp, pp(i), work[i]);
  for (int i : live)
    for (int e = 0; e < 4; ++e) detail::nearest(*d.src, *d.tgts[i], work[i], e);
  for (int i : live)
    r.pair_loss[i] = detail::finish(*d.src, *d.tgts[i], cfg, sp, pp(i), work[i], wgt, gsrc.data() + i * kSourceParams,
                                    r.g.data() + kSourceParams + i * kPairParams, &r.terms[i]);
  double sum = 0;
  for (int i = 0; i < k; ++i) {  // fixed order: identical for any thread count
    sum += r.pair_loss[i];
    for (int j = 0; j < kSourceParams; ++j) r.g[j] += gsrc[i * kSourceParams + j];
  }
  r.loss = sum / k;
  for (size_t j = 0; j < r.g.size(); ++j)
    if (r.frozen[j]) r.g[j] = 0;
  ++r.step;
  const AdamCoefficients ac{cfg.lr, 0.9, 0.999, 1e-8 * cfg.eps_scale, r.step};
  if (r.pair_done.empty()) {
    adam_update(r.p.data(), r.m.data(), r.v.data(), r.g.data(), int64_t(r.p.size()), ac);
  } else {  // a stopped pair's moments would still move it: step only the live blocks
    adam_update(r.p.data(), r.m.data(), r.v.data(), r.g.data(), kSourceParams, ac);
    for (int i : live) {
      const size_t o = kSourceParams + size_t(i) * kPairParams;
      AdamCoefficients aci = ac;
      aci.step = ++r.pair_step[i];
      adam_update(r.p.data() + o, r.m.data() + o, r.v.data() + o, r.g.data() + o, kPairParams, aci);
      r.pair_hist[i].push_back(r.pair_loss[i]);
    }
  }
  r.hist.push_back(r.loss);
}

// The group loss at the current parameters (no gradients, no step).
double group_loss(const Run& r, const RunData& d, const MotionConfig& cfg, std::vector<WorkF>& work) {
  const int k = static_cast<int>(d.tgts.size());
  const float* sp = r.p.data();
  double sum = 0;
  for (int i = 0; i < k; ++i) {
    const float* pp = r.p.data() + kSourceParams + i * kPairParams;
    detail::prepare(*d.src, *d.tgts[i], cfg, sp, pp, work[i]);
    for (int e = 0; e < 4; ++e) detail::nearest(*d.src, *d.tgts[i], work[i], e);
    sum += detail::finish<float>(*d.src, *d.tgts[i], cfg, sp, pp, work[i], 1.0f / float(k),
                                 static_cast<float*>(nullptr), static_cast<float*>(nullptr), nullptr);
  }
  return sum / k;
}

// Hinge pivot re-centring (a deviation from the reference, MotionConfig::pivot_recentre_every).
// Rotating about c + delta and translating by l_t - (I - R_t) delta moves every point exactly
// as rotating about c and translating by l_t does, so reconstruction cannot see the pivot
// inside that valley: only 0.0025 |l_t| and the path terms choose it, and Adam crawls along
// it (measured: 16.6% of the diagonal off after 500 epochs). This jumps to the delta
// perpendicular to the axis minimising sum_t |l_t - (I - R_t) delta| (IRLS; with
// A_t = I - R_t, A_t^T A_t = 2 (1 - cos q_t) (I - u u^T)), and keeps the jump only when the
// whole loss (path terms included) does not rise.
void recentre_pivot(Run& r, const RunData& d, const MotionConfig& cfg, std::vector<WorkF>& work) {
  const int k = static_cast<int>(d.tgts.size());
  const Vec3f u = Vec3f(r.p[pidx::kAxis], r.p[pidx::kAxis + 1], r.p[pidx::kAxis + 2]).normalized();
  if (!u.allFinite()) return;
  std::vector<Mat3f> R(static_cast<size_t>(k));
  std::vector<Vec3f> l(static_cast<size_t>(k));
  for (int i = 0; i < k; ++i) {
    const float* pp = r.p.data() + kSourceParams + i * kPairParams;
    R[i] = Eigen::AngleAxisf(pp[pidx::kValue], u).toRotationMatrix();
    l[i] = Vec3f(pp[pidx::kLocal], pp[pidx::kLocal + 1], pp[pidx::kLocal + 2]);
  }
  Vec3f delta = Vec3f::Zero();
  for (int it = 0; it < 20; ++it) {
    Vec3f num = Vec3f::Zero();
    float den = 0;
    for (int i = 0; i < k; ++i) {
      const Mat3f A = Mat3f::Identity() - R[i];
      const float w = 1.0f / std::max((l[i] - A * delta).norm(), 1e-6f);
      num += w * (A.transpose() * l[i]);
      den += w * 2.0f * (1.0f - std::cos(r.p[kSourceParams + i * kPairParams + pidx::kValue]));
    }
    if (!(den > 1e-8f)) return;  // no target rotates: the pivot is not observable here
    const Vec3f next = num / den;
    const bool still = (next - delta).norm() < 1e-7f;
    delta = next;
    if (still) break;
  }
  delta -= delta.dot(u) * u;
  if (!delta.allFinite() || delta.norm() < 1e-6f) return;
  const double before = group_loss(r, d, cfg, work);
  std::vector<float> saved = r.p;
  for (int a = 0; a < 3; ++a) r.p[pidx::kPivot + a] += delta[a];
  for (int i = 0; i < k; ++i) {
    const Vec3f nl = l[i] - (Mat3f::Identity() - R[i]) * delta;
    for (int a = 0; a < 3; ++a) r.p[kSourceParams + i * kPairParams + pidx::kLocal + a] = nl[a];
  }
  if (!(group_loss(r, d, cfg, work) <= before)) r.p = std::move(saved);
}

// The loss of `hist` improved by at most converge_tol (relative) over the last window.
bool flat(const std::vector<double>& hist, int64_t step, const MotionConfig& cfg) {
  if (cfg.converge_window <= 0 || step < cfg.min_epochs) return false;
  if (static_cast<int>(hist.size()) <= cfg.converge_window) return false;
  const double now = hist.back(), old = hist[hist.size() - 1 - cfg.converge_window];
  return old - now <= cfg.converge_tol * std::abs(old);
}

// With per-pair stops each pair stops on its own losses and the run once all have; else the
// run stops on its mean.
bool converged(Run& r, const MotionConfig& cfg) {
  if (r.pair_done.empty()) return flat(r.hist, r.step, cfg);
  bool all = true;
  for (size_t i = 0; i < r.pair_done.size(); ++i) {
    if (!r.pair_done[i] && flat(r.pair_hist[i], r.pair_step[i], cfg)) r.pair_done[i] = 1;
    all = all && r.pair_done[i];
  }
  return all;
}

// A new phase judges convergence afresh: on its own losses, every run and pair live again.
void restart_stops(Run& r) {
  r.done = false;
  r.hist.clear();
  for (auto& h : r.pair_hist) h.clear();
  std::fill(r.pair_done.begin(), r.pair_done.end(), 0);
}

// Runs `epochs` epochs (or until convergence when `converge`) of every run not done.
void optimise(std::vector<Run*>& runs, const std::vector<RunData>& data, const MotionConfig& cfg, int epochs,
              bool converge, bool coarse) {
  if (runs.empty() || epochs <= 0) return;
  size_t kmax = 0;
  for (const auto& d : data) kmax = std::max(kmax, d.tgts.size());
  WorkPool pool(static_cast<int>(kmax));
  const bool recentre = cfg.type == MotionType::kRotation && cfg.free.local && cfg.pivot_recentre_every > 0;
  auto run_one = [&](Run& r, const RunData& d) {
    const int t = thread_index();
    for (int e = 0; e < epochs && !r.done; ++e) {
      // before an epoch, so that the last forward (the returned loss) sees the jumped pivot
      if (recentre && r.step > 0 && r.step % cfg.pivot_recentre_every == 0 && !r.frozen[pidx::kPivot])
        recentre_pivot(r, d, cfg, pool.per_thread[t]);
      epoch(r, d, cfg, pool.per_thread[t], pool.gsrc[t]);
      (coarse ? r.epochs_coarse : r.epochs_full) += 1;
      if (converge && converged(r, cfg)) r.done = true;
    }
  };
  // Whole runs, each to the next free thread (runs stop at different epochs, so a static
  // split idles one thread while the other finishes); a single run stays on this thread.
  parallel_for_dynamic(
      0, int64_t(runs.size()), [&](int64_t i) { run_one(*runs[i], data[i]); }, 2);
}

Run make_run(int group, int init, int option, int k, const Vec3f& axis, const Vec3f& pivot, const MotionConfig& cfg,
             bool freeze_source) {
  Run r;
  r.group = group, r.init = init, r.option = option;
  const size_t n = kSourceParams + static_cast<size_t>(k) * kPairParams;
  r.p.assign(n, 0.0f), r.m.assign(n, 0.0f), r.v.assign(n, 0.0f), r.g.assign(n, 0.0f);
  r.frozen.assign(n, 0);
  for (int a = 0; a < 3; ++a) r.p[pidx::kAxis + a] = axis[a], r.p[pidx::kPivot + a] = pivot[a];
  if (freeze_source || cfg.type == MotionType::kTranslation)  // slider pivot: fixed OBB centre
    for (int a = 0; a < 3; ++a) r.frozen[pidx::kPivot + a] = 1;
  if (freeze_source || (cfg.type == MotionType::kTranslation ? cfg.slider_box_axes : cfg.hinge_box_axes))
    for (int a = 0; a < 3; ++a) r.frozen[pidx::kAxis + a] = 1;
  for (int i = 0; i < k; ++i) {
    r.p[kSourceParams + i * kPairParams + pidx::kValue] = float(cfg.value_init);
    char* f = r.frozen.data() + kSourceParams + i * kPairParams;
    if (!cfg.free.local)
      for (int a = 0; a < 3; ++a) f[pidx::kLocal + a] = 1;
    if (!cfg.free.global) {
      f[pidx::kPhi] = 1;
      for (int a = 0; a < 3; ++a) f[pidx::kGlobal + a] = 1;
    }
    if (!cfg.free.deform)
      for (int a = 0; a < 6; ++a) f[pidx::kDeformM + a] = f[pidx::kDeformB + a] = 1;
  }
  r.pair_loss.assign(static_cast<size_t>(k), 0.0f);
  r.terms.assign(static_cast<size_t>(k), LossTerms{});
  return r;
}

// A seeded subset of n of the rows of P (all when n <= 0 or n >= rows).
std::vector<int32_t> subset(int64_t rows, int n, Rng rng) {
  std::vector<int32_t> idx(static_cast<size_t>(rows));
  std::iota(idx.begin(), idx.end(), 0);
  if (n <= 0 || n >= rows) return idx;
  for (int i = 0; i < n; ++i) std::swap(idx[i], idx[i + rng.below(uint64_t(rows - i))]);
  idx.resize(static_cast<size_t>(n));
  std::sort(idx.begin(), idx.end());
  return idx;
}

// The coarse phase's seeded subsets of joint `id`'s moving and base points: the same whether
// the joint is a source or a target, in a fit or a validation.
struct CoarseSubsets {
  std::vector<int32_t> moving, base;
};
CoarseSubsets coarse_subsets(const MotionJoint& j, int32_t id, const MotionConfig& cfg, const Rng& base_rng) {
  return {subset(j.moving.rows(), cfg.coarse_points, base_rng.split(uint64_t(id) * 2)),
          subset(j.base.rows(), cfg.coarse_points, base_rng.split(uint64_t(id) * 2 + 1))};
}

void fill_fit(MotionFit& f, const Run& r, const MotionConfig& cfg, const MotionJoint& src) {
  f.type = cfg.type;
  Vec3f a(r.p[0], r.p[1], r.p[2]);
  f.axis = a.normalized();
  f.axis_snapped = f.axis;
  f.pivot = cfg.type == MotionType::kRotation ? Vec3f(r.p[3], r.p[4], r.p[5]) : src.moving_box.c;
  const int k = static_cast<int>(r.pair_loss.size());
  f.values.resize(static_cast<size_t>(k));
  for (int i = 0; i < k; ++i) f.values[i] = r.p[kSourceParams + i * kPairParams + pidx::kValue];
  f.pair_loss = r.pair_loss;
  f.terms = r.terms;
  f.group_loss = r.loss;
  f.init = r.init;
  f.prealign_option = r.option;
}

}  // namespace

MotionFit fit_motion_run(const MotionJoint& source, std::span<const MotionJoint* const> targets, const Vec3f& axis0,
                         const Vec3f& pivot0, const MotionConfig& cfg, MotionStats* stats) {
  UKMD_CHECK(!targets.empty(), "[pipeline] fit_motion_run: no targets");
  const int k = static_cast<int>(targets.size());
  SourceF src;
  src.build(source, cfg, nullptr, nullptr);
  std::vector<TargetF> tg(static_cast<size_t>(k));
  RunData d{&src, {}};
  for (int i = 0; i < k; ++i) tg[i].build(*targets[i], nullptr, nullptr), d.tgts.push_back(&tg[i]);
  const Vec3f pivot = cfg.type == MotionType::kRotation ? pivot0 : source.moving_box.c;
  Run r = make_run(0, -1, 0, k, axis0, pivot, cfg, false);
  std::vector<Run*> runs{&r};
  std::vector<RunData> data{d};
  optimise(runs, data, cfg, cfg.epochs, cfg.converge_window > 0, false);
  MotionFit f;
  fill_fit(f, r, cfg, source);
  f.epochs = r.epochs_full;
  if (stats) stats->pair_epochs += r.epochs_full * k;
  return f;
}

namespace {

// The pre-alignment options a fit tries: 1, 2 (hinges only) or 0 (none).
std::vector<int> prealign_options(const MotionConfig& cfg) {
  std::vector<int> options;
  if (cfg.prealign_option1) options.push_back(1);
  if (cfg.prealign_option2 && cfg.type == MotionType::kRotation) options.push_back(2);
  if (options.empty()) options.push_back(0);  // no pre-alignment
  return options;
}

void check_groups(std::span<const MotionJoint> joints, std::span<const MotionGroup> groups) {
  for (const auto& g : groups) {
    UKMD_CHECK(!g.targets.empty(), "[pipeline] fit_motion: a group without targets");
    UKMD_CHECK(g.source >= 0 && g.source < int32_t(joints.size()), "[pipeline] fit_motion: bad source");
    for (int32_t t : g.targets)
      UKMD_CHECK(t >= 0 && t < int32_t(joints.size()), "[pipeline] fit_motion: bad target " << t);
  }
}

// What the runs of every group read: per group the source and, per option, the pre-aligned
// targets, at full resolution and (fast profile) on the coarse subsets.
struct GroupData {
  std::vector<int> options;
  bool fast = false;
  std::vector<std::vector<std::vector<PreAlign>>> pre;  // [group][option][target]
  std::vector<SourceF> src, src_c;
  std::vector<std::vector<std::vector<TargetF>>> tgt, tgt_c;  // [group][option][target]

  int option_index(int option) const {
    return static_cast<int>(std::find(options.begin(), options.end(), option) - options.begin());
  }
  RunData data_for(const Run& r, bool coarse) const {
    RunData d;
    const int o = option_index(r.option);
    d.src = coarse ? &src_c[r.group] : &src[r.group];
    for (const auto& t : coarse ? tgt_c[r.group][o] : tgt[r.group][o]) d.tgts.push_back(&t);
    return d;
  }
};

// §4.1, §4.2: pre-alignment of every group's targets and the packed clouds.
void prepare_group_data(std::span<const MotionJoint> joints, std::span<const MotionGroup> groups,
                        const MotionConfig& cfg, MotionStats* stats, PreAlignCache* cache, GroupData& d) {
  const int G = static_cast<int>(groups.size()), no = static_cast<int>(d.options.size());
  const bool fast = d.fast;
  d.pre.assign(size_t(G), std::vector<std::vector<PreAlign>>(size_t(no)));
  d.src.resize(size_t(G)), d.src_c.resize(fast ? size_t(G) : 0);
  d.tgt.resize(size_t(G)), d.tgt_c.resize(size_t(G));
  Rng base_rng(cfg.seed);
  for (int g = 0; g < G; ++g) {
    const MotionGroup& grp = groups[g];
    const MotionJoint& S = joints[grp.source];
    const int k = static_cast<int>(grp.targets.size());
    std::vector<const MotionJoint*> tptr;
    for (int32_t t : grp.targets) tptr.push_back(&joints[t]);
    d.src[g].build(S, cfg, nullptr, nullptr);
    if (fast) {
      const CoarseSubsets c = coarse_subsets(S, grp.source, cfg, base_rng);
      d.src_c[g].build(S, cfg, &c.moving, &c.base);
    }
    d.tgt[g].resize(size_t(no)), d.tgt_c[g].resize(size_t(no));
    for (int o = 0; o < no; ++o) {
      auto& pre = d.pre[g][o];
      if (d.options[o] > 0) {
        pre = prealign_targets_cached(S, grp.source, tptr, grp.targets, d.options[o], cfg.prealign, cache,
                                      stats ? &stats->prealign_steps : nullptr);
      } else {
        pre.assign(size_t(k), PreAlign{});
      }
      d.tgt[g][o].resize(size_t(k));
      if (fast) d.tgt_c[g][o].resize(size_t(k));
      for (int i = 0; i < k; ++i) {
        const MotionJoint moved = apply_prealign(*tptr[i], pre[i]);
        d.tgt[g][o][i].build(moved, nullptr, nullptr);
        if (!fast) continue;
        const CoarseSubsets c = coarse_subsets(moved, grp.targets[i], cfg, base_rng);
        d.tgt_c[g][o][i].build(moved, &c.moving, &c.base);
      }
    }
  }
}

// What a run is chosen by (MotionConfig::select_pairs): E_g, or the mean of its m smallest
// pair losses (summed in double, ascending).
double selection_score(const Run& r, int m) {
  const int k = static_cast<int>(r.pair_loss.size());
  if (m <= 0 || m >= k) return r.loss;
  std::vector<float> l = r.pair_loss;
  std::partial_sort(l.begin(), l.begin() + m, l.end());
  double sum = 0;
  for (int i = 0; i < m; ++i) sum += l[size_t(i)];
  return sum / m;
}

// The best `keep` runs (0: all) of each group by their last selection score (stable: ties
// keep the earlier run); the others are marked pruned. Returns the kept runs per group, in run
// order.
std::vector<std::vector<int>> keep_best(std::vector<Run>& runs, const std::vector<std::vector<int>>& group_runs,
                                        int keep, int select_pairs) {
  std::vector<std::vector<int>> kept;
  for (const std::vector<int>& gr : group_runs) {
    std::vector<std::pair<double, int>> ranked;  // (score, run), ties in the group's order
    for (int i : gr) ranked.emplace_back(selection_score(runs[size_t(i)], select_pairs), i);
    std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<int> order;
    for (const auto& r : ranked) order.push_back(r.second);
    const int n = keep > 0 ? std::min<int>(keep, int(order.size())) : int(order.size());
    for (int j = n; j < int(order.size()); ++j) runs[order[j]].pruned = true;
    order.resize(size_t(n));
    std::sort(order.begin(), order.end());
    kept.push_back(std::move(order));
  }
  return kept;
}

std::vector<int> flatten(const std::vector<std::vector<int>>& groups) {
  std::vector<int> all;
  for (const auto& g : groups) all.insert(all.end(), g.begin(), g.end());
  std::sort(all.begin(), all.end());
  return all;
}

// §4.8 schedule over all runs (group-major, then option, then init). Fast profile: a coarse
// phase (after prune_epochs only the best prune_keep runs of each group go on), then the
// best keep_inits runs of each group by coarse E_g go on, on the coarse subsets until their
// last full_epochs (0: none), and at full resolution for those.
void run_schedule(std::vector<Run>& runs, const std::vector<std::vector<int>>& group_runs, const GroupData& d,
                  const MotionConfig& cfg) {
  auto launch = [&](const std::vector<int>& which, bool coarse, int epochs, bool converge) {
    std::vector<Run*> rp;
    std::vector<RunData> dd;
    for (int i : which) rp.push_back(&runs[i]), dd.push_back(d.data_for(runs[i], coarse));
    optimise(rp, dd, cfg, epochs, converge, coarse);
  };
  std::vector<int> all(runs.size());
  std::iota(all.begin(), all.end(), 0);
  if (!d.fast) {
    launch(all, false, cfg.epochs, cfg.converge_window > 0);
    return;
  }
  const int coarse = std::min(cfg.coarse_epochs, cfg.epochs);
  std::vector<std::vector<int>> alive = group_runs;
  if (cfg.prune_epochs > 0 && cfg.prune_epochs < coarse) {
    launch(all, true, cfg.prune_epochs, false);
    alive = keep_best(runs, group_runs, cfg.prune_keep, cfg.select_pairs);
    launch(flatten(alive), true, coarse - cfg.prune_epochs, false);
  } else {
    launch(all, true, coarse, false);
  }
  const std::vector<int> kept = flatten(keep_best(runs, alive, cfg.keep_inits, cfg.select_pairs));
  const int rest = cfg.epochs - coarse;
  const int full = cfg.full_epochs > 0 ? std::min(cfg.full_epochs, rest) : rest;
  launch(kept, true, rest - full, cfg.coarse_stop);  // the same coarse losses: the window goes on
  for (int i : kept) restart_stops(runs[i]);         // convergence is judged at full resolution
  launch(kept, false, full, true);
}

// One group's fit: its run with the smallest E_g (or selection score, MotionConfig::select_pairs),
// first over inits then options (strict <), with every run's E_g and epochs.
MotionFit select_fit(const std::vector<Run>& runs, const std::vector<int>& group_runs, const GroupData& d, int g,
                     const MotionJoint& S, const MotionConfig& cfg, MotionStats* stats) {
  int best = -1;
  double best_score = 0;
  std::vector<double> run_loss, run_score;
  std::vector<char> run_pruned;
  int64_t epochs = 0;
  for (int ri : group_runs) {
    const Run& r = runs[ri];
    run_loss.push_back(r.loss);
    run_score.push_back(selection_score(r, cfg.select_pairs));
    run_pruned.push_back(r.pruned ? 1 : 0);
    epochs += r.epochs_full + r.epochs_coarse;
    if (stats) {
      stats->pair_epochs += r.epochs_full * int64_t(r.pair_loss.size());
      stats->coarse_pair_epochs += r.epochs_coarse * int64_t(r.pair_loss.size());
    }
    if (r.pruned) continue;
    if (best < 0 || run_score.back() < best_score) best = ri, best_score = run_score.back();
  }
  const Run& r = runs[best];
  MotionFit f;
  fill_fit(f, r, cfg, S);
  f.run_loss = std::move(run_loss), f.run_score = std::move(run_score), f.run_pruned = std::move(run_pruned);
  f.epochs = epochs;
  f.prealign = d.pre[g][d.option_index(r.option)];
  f.axis_snapped = snap_axis(f.axis, S);
  return f;
}

// |l_t| of pair i at the run's parameters; a slider's l along its axis moves no point (§4.3),
// so only the off-axis part counts.
float local_norm(const Run& r, int i, MotionType type) {
  const float* l = r.p.data() + kSourceParams + i * kPairParams + pidx::kLocal;
  Vec3f v(l[0], l[1], l[2]);
  if (type == MotionType::kTranslation) {
    const Vec3f a = Vec3f(r.p[pidx::kAxis], r.p[pidx::kAxis + 1], r.p[pidx::kAxis + 2]).normalized();
    v -= v.dot(a) * a;
  }
  return v.norm();
}

}  // namespace

std::vector<MotionFit> fit_motion(std::span<const MotionJoint> joints, std::span<const MotionGroup> groups,
                                  const MotionConfig& cfg, MotionStats* stats, PreAlignCache* cache) {
  check_groups(joints, groups);
  const int G = static_cast<int>(groups.size());
  GroupData d;
  d.options = prealign_options(cfg);
  d.fast = cfg.profile == MotionProfile::Fast && cfg.coarse_points > 0 && cfg.coarse_epochs > 0;
  const auto t0 = std::chrono::steady_clock::now();
  prepare_group_data(joints, groups, cfg, stats, cache, d);
  if (stats) stats->prealign_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::vector<Run> runs;
  std::vector<std::vector<int>> group_runs(static_cast<size_t>(G));
  for (int g = 0; g < G; ++g) {
    const auto inits = motion_inits(joints[groups[g].source], cfg);
    const int k = static_cast<int>(groups[g].targets.size());
    for (int option : d.options)
      for (int i = 0; i < static_cast<int>(inits.size()); ++i) {
        group_runs[g].push_back(static_cast<int>(runs.size()));
        runs.push_back(make_run(g, i, option, k, inits[i].axis, inits[i].pivot, cfg, false));
      }
  }
  run_schedule(runs, group_runs, d, cfg);
  std::vector<MotionFit> out;
  out.reserve(static_cast<size_t>(G));
  for (int g = 0; g < G; ++g)
    out.push_back(select_fit(runs, group_runs[g], d, g, joints[groups[g].source], cfg, stats));
  return out;
}

std::vector<MotionValidation> validate_motion(std::span<const MotionJoint> joints, std::span<const MotionGroup> groups,
                                              std::span<const Vec3f> axes, std::span<const Vec3f> pivots,
                                              const MotionConfig& cfg, const RangeConfig& range_cfg) {
  const int G = static_cast<int>(groups.size());
  UKMD_CHECK_EQ(axes.size(), groups.size(), "[pipeline] validate_motion: one axis per group");
  UKMD_CHECK_EQ(pivots.size(), groups.size(), "[pipeline] validate_motion: one pivot per group");
  const int coarse = cfg.coarse_points > 0 && cfg.validation_full_epochs > 0
                         ? std::max(0, cfg.validation_epochs - cfg.validation_full_epochs)
                         : 0;
  std::vector<SourceF> src(static_cast<size_t>(G)), src_c(coarse > 0 ? size_t(G) : 0);
  // Targets are not pre-aligned here: one packed cloud per joint serves every group it is in.
  std::vector<std::unique_ptr<TargetF>> tgt(joints.size()), tgt_c(joints.size());
  std::vector<Run> runs;
  runs.reserve(static_cast<size_t>(G));
  Rng base_rng(cfg.seed);
  for (int g = 0; g < G; ++g) {
    const MotionJoint& S = joints[groups[g].source];
    const int k = static_cast<int>(groups[g].targets.size());
    UKMD_CHECK(k > 0, "[pipeline] validate_motion: a group without targets");
    src[g].build(S, cfg, nullptr, nullptr);
    for (int32_t t : groups[g].targets) {
      if (tgt[t]) continue;
      tgt[t] = std::make_unique<TargetF>();
      tgt[t]->build(joints[t], nullptr, nullptr);
      if (coarse <= 0) continue;
      const CoarseSubsets ct = coarse_subsets(joints[t], t, cfg, base_rng);
      tgt_c[t] = std::make_unique<TargetF>();
      tgt_c[t]->build(joints[t], &ct.moving, &ct.base);
    }
    if (coarse > 0) {
      const CoarseSubsets c = coarse_subsets(S, groups[g].source, cfg, base_rng);
      src_c[g].build(S, cfg, &c.moving, &c.base);
    }
    const Vec3f pivot = cfg.type == MotionType::kRotation ? pivots[g] : S.moving_box.c;
    runs.push_back(make_run(g, -1, 0, k, axes[g], pivot, cfg, true));
    if (cfg.validation_pair_stop && cfg.converge_window > 0) {  // source held: the pairs are independent
      runs.back().pair_done.assign(size_t(k), 0);
      runs.back().pair_hist.resize(size_t(k));
      runs.back().pair_step.assign(size_t(k), 0);
    }
  }
  auto phase = [&](bool c, int epochs, bool converge) {
    std::vector<Run*> rp;
    std::vector<RunData> data;
    for (int g = 0; g < G; ++g) {
      RunData d{c ? &src_c[g] : &src[g], {}};
      for (int32_t t : groups[g].targets) d.tgts.push_back(c ? tgt_c[t].get() : tgt[t].get());
      data.push_back(d);
      rp.push_back(&runs[g]);
    }
    optimise(rp, data, cfg, epochs, converge, c);
  };
  if (coarse > 0) {
    phase(true, coarse, cfg.coarse_stop);  // flat() never stops without a window
    for (Run& r : runs) restart_stops(r);  // convergence is judged at full resolution
  }
  phase(false, cfg.validation_epochs - coarse, true);
  std::vector<MotionValidation> out(static_cast<size_t>(G));
  for (int g = 0; g < G; ++g) {
    const Run& r = runs[g];
    const int k = static_cast<int>(r.pair_loss.size());
    for (int i = 0; i < k; ++i) {
      out[g].values.push_back(r.p[kSourceParams + i * kPairParams + pidx::kValue]);
      out[g].errors.push_back(1000.0f * r.pair_loss[i]);
      out[g].local.push_back(local_norm(r, i, cfg.type));
      out[g].reconstruction.push_back(float(1000.0 * r.terms[size_t(i)].rec));
    }
    out[g].range = motion_range(cfg.type, out[g].values, out[g].errors, range_cfg);
  }
  return out;
}

}  // namespace ukmd::pipeline
