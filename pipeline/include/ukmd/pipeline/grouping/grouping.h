// Initial embedding and grouping (METHOD.md §3, [C train.py:pre_train_func,
// compute_transformation.py]): every ordered pair of joints s -> t (t = s included) is aligned
// by a rigid model, and each source keeps the 16 joints that align best as its cluster; all
// later target choices draw from these clusters.
//
// Rigid model of a pair (11 parameters x = [u(3), q(4), v(3), phi]), source world frame:
//   M'  = R(q/|q|) (M_s - mean M_s) + mean M_s + u            (moving part, about its centroid)
//   X'' = R_y(phi) (X - c) + c + v,  X = [M'; B_s], c = mean X  (whole joint about +Y)
//   l_st = CD^2(M'', M_t) / |z^m_t|^2 + CD^2(B'', B_t) / |z^b_t|^2
// with z the target's half-extents (moving OBB, base Y-aligned box). The deformation
// parameters of the reference never enter its loss and are left out (§3). Forward and backward
// are fused (rigid_align_loss): chamfer nearest neighbours, then the chain rule by hand.
// Optimisation per pair: `restarts` Adam runs (lr 0.005, 700 epochs, phi0 = r pi/2, q reset,
// u and v carried over [C]); the pair's loss is the minimum over restarts of the last forward
// value. D[s][t] = 1000 (l*_st + 10 [component counts differ]); cluster_s = the 16 t != s with
// the smallest D[s][t] (ties to the lower index).
// Past candidates + 1 joints (GroupingConfig::candidates) only each source's best candidates
// by a coarse pass are aligned in full (pair pruning, METHOD.md §3).
// Threading: pairs are independent and spread over parallel_for; results do not depend on the
// thread count.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "ukmd/engine/chamfer.h"
#include "ukmd/engine/types.h"
#include "ukmd/pipeline/load/joint.h"

namespace ukmd::pipeline {

// §3 initial embedding (rigid pairwise alignment) and clustering.
struct GroupingConfig {
  int points = 1024;                    // points of each cloud used by the fit (first rows of M, B) [C]
  int restarts = 4;                     // phi0 in {0, pi/2, pi, 3pi/2} [C]
  int epochs = 700;                     // pre_annotate_transformation_max_epoch [C], [S]
  double lr = 0.005;                    // pre_annotate_optim_learning_rate [C]
  bool warm_start_translations = true;  // [C] quirk: u, v carry over between restarts
  int converge_window = 0;              // fast: stop a restart when its loss improved by less than
  double converge_tol = 0;              //   converge_tol (relative) over converge_window epochs
  int min_epochs = 0;                   // never stop a restart before this many epochs
  double amplifier = 1000;              // recon_error_amplifier [C]
  double mismatch_penalty = 10;         // +10 when point-component counts differ [C]; [P]: similarity 0
  int cluster_size = 16;                // joint_cluster_size [C], [P]
  // Pair pruning (not in [C]): with candidates = m > 0 and more than m + 1 joints, every
  // ordered pair s != t is first aligned on the first candidate_points points of each cloud
  // (the same schedule otherwise), and only the m best targets of each source by that coarse
  // loss are aligned in full; the pairs left out get kNotAligned. The clusters then come from
  // the full alignments of the candidates alone. Why: the full alignment of every pair grows
  // as n^2 and dominates a large collection (bench/RESULTS.md, time against joints).
  int candidates = 0;         // 0: every ordered pair, s = t included (the reference)
  int candidate_points = 32;  // points per cloud of the coarse pass
  int candidate_epochs = 60;  // at most this many epochs per restart in the coarse pass
};

// D[s][t] of a pair that pruning left out: sorts after every aligned pair.
inline constexpr double kNotAligned = 1e300;

// One pair's clouds (rows are points, source world frame) and target weights.
template <class T>
struct RigidPair {
  const PointsT<T>* Ms = nullptr;  // #M x 3 source moving cloud
  const PointsT<T>* Bs = nullptr;  // #B x 3 source base cloud
  const PointsT<T>* Mt = nullptr;  // target moving cloud
  const PointsT<T>* Bt = nullptr;  // target base cloud
  T wm = 1, wb = 1;                // 1 / |z^m_t|^2, 1 / |z^b_t|^2
};

inline constexpr int kRigidParams = 11;  // u(3) q(4) v(3) phi(1)

// The nearest-neighbour clouds of one pair kept between its loss evaluations (float): after the
// first evaluation each cloud of 512 points or more is put in space order, which later
// evaluations keep, since the source's clouds only move rigidly and the targets not at all
// (chamfer.h NearestCloud::order_by_space: the same neighbours, fewer target blocks scanned).
struct RigidWork {
  NearestCloud moving[2], base[2];  // [0] the moved source cloud, [1] the target's
  bool ordered = false;
};

// The loss l_st at parameters x; when grad is non-null, also dl/dx (overwritten). float uses
// the engine chamfer, double the O(nm) reference (gradient checks). work (float, optional)
// carries the clouds from one evaluation of the pair to the next; the values and indices are
// the same with or without it.
template <class T>
T rigid_align_loss(const std::array<T, kRigidParams>& x, const RigidPair<T>& pair, std::array<T, kRigidParams>* grad,
                   RigidWork* work = nullptr);

// Initial parameters: u = v = 0, q = (1, 0, 0, 0), phi = 0.
std::array<double, kRigidParams> rigid_identity();

// Minimum over restarts of the last-epoch loss of one pair (float clouds).
double align_pair(const RigidPair<float>& pair, const GroupingConfig& cfg, int64_t* epochs = nullptr);

struct Grouping {
  int32_t n = 0;
  std::vector<double> distance;                // n x n row-major: D[s][t]
  std::vector<std::vector<int32_t>> clusters;  // per s: cluster_size nearest t != s, ascending D
  int64_t epochs = 0;                          // optimiser steps over all pairs and restarts
};

// progress(done_pairs, total_pairs) is called from the calling thread between blocks of rows.
Grouping compute_grouping(std::span<const Joint> joints, const GroupingConfig& cfg,
                          const std::function<void(int64_t, int64_t)>& progress = {});

// D[s][t] of the given ordered pairs p = s n + t (one process's share of compute_grouping, the
// same values; each pair is aligned on its own, so a share gives the values the whole would);
// `epochs` (if set) gets their optimiser steps added. progress(done, #pairs) as above.
std::vector<double> grouping_distances(std::span<const Joint> joints, const GroupingConfig& cfg,
                                       std::span<const int64_t> pairs, int64_t* epochs = nullptr,
                                       const std::function<void(int64_t, int64_t)>& progress = {});

// Aligns `pairs` with the given settings and returns their D in pair order, adding the
// optimiser steps to *epochs: grouping_distances in one process, or a share of the pairs per
// process gathered across them (ukmd-run under MPI).
using PairAligner =
    std::function<std::vector<double>(const GroupingConfig&, std::span<const int64_t> pairs, int64_t* epochs)>;

// §3 over n joints with `align` running the alignments: every pair, or with pruning the coarse
// pass, the candidates and their full alignment; then the clusters. compute_grouping is this
// with grouping_distances.
Grouping group_joints(int32_t n, const GroupingConfig& cfg, const PairAligner& align);

// The pruning steps group_joints composes. Pruning applies when cfg.candidates > 0 and
// n - 1 > cfg.candidates.
bool grouping_prunes(const GroupingConfig& cfg, int32_t n);
// Every ordered pair (0 .. n^2 - 1) without pruning; the pairs s != t with it.
std::vector<int64_t> grouping_pairs(const GroupingConfig& cfg, int32_t n);
// The coarse pass's settings: cfg on candidate_points points, at most candidate_epochs epochs.
GroupingConfig coarse_grouping_config(const GroupingConfig& cfg);
// The pairs to align in full: per source s, the cfg.candidates targets t != s of smallest
// coarse value (ties to the lower t), ascending p. `pairs` and `coarse` as from grouping_pairs
// and grouping_distances(coarse_grouping_config(cfg), pairs).
std::vector<int64_t> grouping_candidates(std::span<const int64_t> pairs, std::span<const double> coarse, int32_t n,
                                         int m);
// The n x n matrix: values[i] at pairs[i], kNotAligned elsewhere.
std::vector<double> distance_matrix(int32_t n, std::span<const int64_t> pairs, std::span<const double> values);

// The clusters of a distance matrix (n x n row-major): per s, the k smallest t != s.
std::vector<std::vector<int32_t>> clusters_from_distance(std::span<const double> D, int32_t n, int k);

}  // namespace ukmd::pipeline
