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
};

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

// The loss l_st at parameters x; when grad is non-null, also dl/dx (overwritten). float uses
// the engine chamfer, double the O(nm) reference (gradient checks).
template <class T>
T rigid_align_loss(const std::array<T, kRigidParams>& x, const RigidPair<T>& pair, std::array<T, kRigidParams>* grad);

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

// D[s][t] of the ordered pairs p = s n + t in [p0, p1) (one process's share of
// compute_grouping, the same values); `epochs` (if set) gets their optimiser steps.
// progress(done, p1 - p0) as above.
std::vector<double> grouping_distances(std::span<const Joint> joints, const GroupingConfig& cfg, int64_t p0, int64_t p1,
                                       int64_t* epochs = nullptr,
                                       const std::function<void(int64_t, int64_t)>& progress = {});

// The clusters of a distance matrix (n x n row-major): per s, the k smallest t != s.
std::vector<std::vector<int32_t>> clusters_from_distance(std::span<const double> D, int32_t n, int k);

}  // namespace ukmd::pipeline
