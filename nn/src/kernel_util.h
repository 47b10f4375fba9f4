// Private helpers shared by the nn kernels: Eigen views over raw row-major buffers, the
// fixed row blocking every reduction over rows uses, and the block scheduler.
//
// Row blocking: rows [0, M) are cut into at most kMaxBlocks outer blocks made of whole
// sub-blocks of kSubRows rows. The cut depends on M only, never on the thread count, so
// per-block partial sums combined in block order give bit-identical results for any number
// of threads. Sub-blocks are the unit of cache reuse (a [256, 512] float tile is 512 KiB,
// L2-resident), outer blocks the unit of parallel work, handed out dynamically (for_blocks).
#pragma once

// GCC 12 reports false -Wmaybe-uninitialized inside Eigen's AVX-512 GEMM kernels (in the
// intrinsic headers, through inlining); the diagnostic is location-based, so it is silenced
// for the headers included here only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <Eigen/Core>
#pragma GCC diagnostic pop
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <limits>

#include "ukmd/engine/parallel.h"

namespace ukmd::nn::detail {

template <class T>
using RowMat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <class T>
using MapMat = Eigen::Map<RowMat<T>>;
template <class T>
using CMapMat = Eigen::Map<const RowMat<T>>;
template <class T>
using CMapRowVec = Eigen::Map<const Eigen::Matrix<T, 1, Eigen::Dynamic>>;

inline constexpr int64_t kSubRows = 256;

// Below this much work (multiply-adds, or element updates) a loop runs on the calling thread:
// a parallel region costs microseconds, and a scheduler time slice when the machine is
// oversubscribed. Passed as parallel_for's min_parallel.
inline constexpr int64_t kParallelWork = 1 << 21;
inline int64_t serial_below(int64_t work) { return work >= kParallelWork ? 1 : std::numeric_limits<int64_t>::max(); }
inline constexpr int64_t kMaxBlocks = 32;

// f(i, worker) for every block i in [0, count), handed out one at a time from an atomic
// counter to at most num_threads() workers (worker in [0, workers), see block_workers).
// Blocks write separate slots, so results do not depend on which worker ran which block;
// and on a busy machine a descheduled thread holds up one block, not a static share.
// Serial below kParallelWork.
inline int block_workers(int64_t count, int64_t work) {
  if (work < kParallelWork) return 1;
  return static_cast<int>(std::max<int64_t>(1, std::min<int64_t>(num_threads(), count)));
}

template <class F>
void for_blocks(int64_t count, int64_t work, F&& f) {
  const int workers = block_workers(count, work);
  if (workers <= 1) {
    for (int64_t i = 0; i < count; ++i) f(i, 0);
    return;
  }
  std::atomic<int64_t> next{0};
  parallel_chunks(0, workers, [&](int64_t w, int64_t, int) {
    for (int64_t i = next.fetch_add(1, std::memory_order_relaxed); i < count;
         i = next.fetch_add(1, std::memory_order_relaxed))
      f(i, static_cast<int>(w));
  });
}

struct RowBlocks {
  int64_t rows = 0, per = 0, count = 0;
  int64_t begin(int64_t i) const { return std::min(rows, i * per); }
  int64_t end(int64_t i) const { return std::min(rows, (i + 1) * per); }
};

inline RowBlocks row_blocks(int64_t rows) {
  const int64_t subs = std::max<int64_t>(1, (rows + kSubRows - 1) / kSubRows);
  const int64_t subs_per = (subs + kMaxBlocks - 1) / kMaxBlocks;
  RowBlocks b;
  b.rows = rows;
  b.per = subs_per * kSubRows;
  b.count = std::max<int64_t>(1, (rows + b.per - 1) / b.per);
  return b;
}

// Chan et al.'s pairwise merge of (count, mean, M2) statistics: exact in exact arithmetic and
// stable, unlike sum-of-squares minus squared mean.
inline void chan_merge(double& n_a, double& mean_a, double& m2_a, double n_b, double mean_b, double m2_b) {
  if (n_b == 0) return;
  const double n = n_a + n_b;
  const double delta = mean_b - mean_a;
  mean_a += delta * n_b / n;
  m2_a += m2_b + delta * delta * n_a * n_b / n;
  n_a = n;
}

}  // namespace ukmd::nn::detail

namespace ukmd::nn::detail {

// Adds the per-channel (count, mean, M2) of rows z [len, c] into a running block
// accumulator (n, mean[c], m2[c]). scratch: 3 c values. The sub-block mean and the squared
// deviations from it are summed in T (short sums over at most kSubRows rows, vectorised over
// channels), the merge is in double.
template <class T>
void accumulate_stats(const T* __restrict z, int64_t len, int64_t c, double& n, double* __restrict mean,
                      double* __restrict m2, T* __restrict scratch) {
  if (len <= 0) return;
  T* __restrict s = scratch;
  std::fill_n(s, c, T(0));
  for (int64_t r = 0; r < len; ++r) {
    const T* zr = z + r * c;
    for (int64_t j = 0; j < c; ++j) s[j] += zr[j];
  }
  const T inv = T(1) / static_cast<T>(len);
  for (int64_t j = 0; j < c; ++j) s[j] *= inv;  // now the sub-block mean
  // Second pass over the (cache-hot) tile for the deviations; the sub-block means are
  // refined by one correction term so that float rounding in the mean does not bias M2.
  T* __restrict d1 = scratch + c;
  T* __restrict d2 = scratch + 2 * c;
  std::fill_n(d1, 2 * c, T(0));
  for (int64_t r = 0; r < len; ++r) {
    const T* zr = z + r * c;
    for (int64_t j = 0; j < c; ++j) {
      const T d = zr[j] - s[j];
      d1[j] += d;
      d2[j] += d * d;
    }
  }
  for (int64_t j = 0; j < c; ++j) {
    // Corrected two-pass (Chan, Golub, LeVeque): M2 = sum d^2 - (sum d)^2 / len.
    const double sd = d1[j];
    const double mb = double(s[j]) + sd / double(len);
    const double m2b = double(d2[j]) - sd * sd / double(len);
    double nn = n, mm = mean[j], qq = m2[j];
    chan_merge(nn, mm, qq, double(len), mb, m2b);
    mean[j] = mm, m2[j] = qq;
  }
  n += double(len);
}

}  // namespace ukmd::nn::detail
