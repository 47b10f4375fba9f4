// Internal: the data and the three stages of the fused per-pair motion loss (motion_loss.h).
//   prepare  parameters -> affine maps (with forward-mode partials) -> transformed clouds
//   nn       one of the four nearest-neighbour directions (independent: may run in parallel)
//   finish   Chamfer values and point gradients, the penalty terms, chain to parameters
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "motion_dual.h"
#include "ukmd/engine/chamfer.h"
#include "ukmd/engine/penetration.h"
#include "ukmd/pipeline/motion/motion_loss.h"

namespace ukmd::pipeline::detail {

inline constexpr int kNP = kSourceParams + kPairParams;  // 26 partials carried forward

template <class T>
using Pts = Eigen::Matrix<T, Eigen::Dynamic, 3, Eigen::RowMajor>;

template <class T>
struct BoxT {
  M3<T> R;  // columns = axes
  V3<T> c, z;
};

template <class T>
BoxT<T> to_box(const Box& b);

// Everything of the source joint the loss reads, in T. Col_0 is computed at construction.
template <class T>
struct SourceData {
  Pts<T> ms, bs;  // source clouds (may be point subsets: coarse phase)
  V3<T> mean_ms{}, mean_bs{};
  BoxT<T> mbox, bbox;            // OBB of M_s, Y-aligned box of B_s
  std::vector<T> bsx, bsy, bsz;  // bs as structure of arrays, for the collision kernel
  Pts<T> cm, cb;                 // contact points (gathered multisets)
  NearestCloud soa_cb;           // float only: cb centred on cb_ref, for the detachment queries
  V3<T> cb_ref{};
  NearestCloud order_ms, order_bs;  // float only: ms and bs in space order; their index and slot
                                    // lay out the moved clouds (PairWork soa_m4, soa_b4)
  T col0 = 0;                       // rest-pose collision (hinge and slider: at q = 0)
  T col_scale = 1;                  // full / used base points (keeps the summed collision comparable)
  bool has_base = false;
  void build(const MotionJoint& j, const MotionConfig& cfg, const std::vector<int32_t>* msub,
             const std::vector<int32_t>* bsub);
};

template <class T>
struct TargetData {
  Pts<T> mt, bt;
  T inv_sigma_m = 0, inv_sigma_b = 0;  // 1/|z_t|^2 of the target's boxes
  V3<T> ref{};                         // centring point of the SIMD layout
  NearestCloud soa_m, soa_b;           // float only, in space order
  void build(const MotionJoint& j, const std::vector<int32_t>* msub, const std::vector<int32_t>* bsub);
};

template <class T>
struct PairWork {
  using D = Dual<T, kNP>;
  M3<D> Am, Ab;
  V3<D> bm, bb;
  Pts<T> m4, b4;
  // float only: the moved clouds, in the space order of the source's rest clouds (speed only:
  // any order finds the same neighbours, on AVX2 up to exact ties)
  NearestCloud soa_m4, soa_b4;
  // nearest neighbours: [0] moving fwd (M4 -> M_t), [1] moving bwd, [2] base fwd, [3] base bwd
  std::vector<int32_t> nn[4];
  // detachment scratch, reused at every path sample: moved contacts (hinge), their nearest
  // base contacts, the per-point distance terms and the k smallest of them
  std::vector<V3<T>> mp;
  NearestCloud soa_cm;  // float only
  std::vector<int32_t> carg, sel;
  std::vector<T> cand;
  KSmallestWork<T> ksel;
  // per path sample: mean_k_smallest's bound for the detachment term, kept from the last
  // evaluation (speed only: the selection does not depend on it)
  std::vector<T> det_bound;
};

// src_params: kSourceParams, pair_params: kPairParams.
template <class T>
void prepare(const SourceData<T>& s, const TargetData<T>& t, const MotionConfig& cfg, const T* src_params,
             const T* pair_params, PairWork<T>& w);

// direction 0..3 as in PairWork::nn; a no-op for base directions without a base.
template <class T>
void nearest(const SourceData<T>& s, const TargetData<T>& t, PairWork<T>& w, int direction);

// Loss value (terms optional); accumulates weight * dL into g_src / g_pair when non-null.
template <class T>
T finish(const SourceData<T>& s, const TargetData<T>& t, const MotionConfig& cfg, const T* src_params,
         const T* pair_params, PairWork<T>& w, T weight, T* g_src, T* g_pair, LossTerms* terms);

}  // namespace ukmd::pipeline::detail
