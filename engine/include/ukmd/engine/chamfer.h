// Squared bidirectional Chamfer distance (pipeline/METHOD.md §0), batched over many cloud pairs:
//   CD(X, Y) = mean_{x in X} min_{y in Y} |x - y|^2 + mean_{y in Y} min_{x in X} |x - y|^2.
// The forward pass keeps the nearest-neighbour index of every point both ways, so the
// backward pass is O(#X + #Y) gathers: d/dx |x - y|^2 = 2 (x - y).
// Pairs of different sizes are passed flat: all X clouds concatenated in one #X x 3 array
// with offsets (pair p owns rows [x_off[p], x_off[p+1])), likewise Y.
// Two exact nearest-neighbour paths: a blocked SIMD brute force (AVX-512, AVX2 or scalar)
// and a nanoflann KD-tree for large targets, chosen per direction by target size. Both
// report the exact squared distance |x - y|^2 of the chosen neighbour, so the path only
// changes a result by float rounding (and the index in near-ties).
// Threading: work is split over parallel_for in a fixed way and every output slot has one
// writer, so results are bit-identical for any thread count. Calls are reentrant as long as
// each uses its own ChamferResult / ChamferWorkspace.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "ukmd/engine/types.h"

namespace ukmd {

enum class ChamferPath { Auto, Brute, KdTree };
// ISA of the brute-force kernel; Best is the widest compiled in. The twins exist so that
// tests can compare them; a request for an ISA that is not compiled in falls back to Scalar.
enum class ChamferIsa { Best, Avx512, Avx2, Scalar };

struct ChamferOptions {
  ChamferPath path = ChamferPath::Auto;
  ChamferIsa isa = ChamferIsa::Best;
  // Auto uses the KD-tree for a direction whose target cloud has at least this many points
  // and whose query cloud at least kdtree_min_queries (a tree must pay for its build).
  int64_t kdtree_min_target = 16384;
  int64_t kdtree_min_queries = 256;
};

// The ISA that ChamferIsa::Best resolves to in this build ("avx512", "avx2" or "scalar").
const char* chamfer_best_isa();

// Forward outputs; vectors are resized (capacity is reused across calls).
struct ChamferResult {
  std::vector<float> value;      // #pairs: CD(X_p, Y_p)
  std::vector<int32_t> x_nn;     // #X: nearest y of each x, index local to its pair's Y
  std::vector<int32_t> y_nn;     // #Y: nearest x of each y, index local to its pair's X
  std::vector<float> x_sq_dist;  // #X: |x - y_nn(x)|^2
  std::vector<float> y_sq_dist;  // #Y: |y - x_nn(y)|^2
};

// Scratch (SIMD layouts, KD-trees) reused across calls; opaque.
class ChamferWorkspace {
 public:
  ChamferWorkspace();
  ~ChamferWorkspace();
  ChamferWorkspace(const ChamferWorkspace&) = delete;
  ChamferWorkspace& operator=(const ChamferWorkspace&) = delete;
  struct Impl;
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// X #X x 3 and Y #Y x 3 concatenated clouds; x_off, y_off #pairs+1 row offsets starting at 0
// and ending at #X / #Y; every cloud non-empty. ws may be null (a temporary is used).
void chamfer_forward(const Points& X, std::span<const int64_t> x_off, const Points& Y, std::span<const int64_t> y_off,
                     ChamferResult& out, const ChamferOptions& opt = {}, ChamferWorkspace* ws = nullptr);

// Accumulates (+=) the gradient of sum_p g[p] * CD(X_p, Y_p) into dX (#X x 3) and dY
// (#Y x 3); either may be null when not needed. fwd is chamfer_forward's result for the
// same inputs, g has #pairs entries. dX and dY must already have the right size.
void chamfer_backward(const Points& X, std::span<const int64_t> x_off, const Points& Y, std::span<const int64_t> y_off,
                      const ChamferResult& fwd, std::span<const float> g, Points* dX, Points* dY);

// One pair: X #X x 3, Y #Y x 3, both non-empty.
ChamferResult chamfer(const Points& X, const Points& Y, const ChamferOptions& opt = {});

// ---------------------------------------------------------------------------------------
// Gradients for fixed nearest neighbours, on raw row-major arrays, templated so that float
// fits and double gradient checks run the same code. d/dx |x - y|^2 = 2 (x - y).

// One pair: accumulates (+=) g dCD/dX into dX (nx x 3) and g dCD/dY into dY (ny x 3); either
// may be null. X nx x 3, Y ny x 3; x_nn (nx), y_nn (ny) local indices.
template <class T>
void chamfer_scatter(const T* X, int64_t nx, const T* Y, int64_t ny, const int32_t* x_nn, const int32_t* y_nn, T g,
                     T* dX, T* dY) {
  // one direction: each query q with its nearest r gets +w (q - r), r gets -w (q - r)
  const auto one_way = [](const T* Q, int64_t nq, const T* R, const int32_t* nn, T w, T* dQ, T* dR) {
    for (int64_t i = 0; i < nq; ++i) {
      const int64_t j = nn[i];
      for (int d = 0; d < 3; ++d) {
        const T v = w * (Q[3 * i + d] - R[3 * j + d]);
        if (dQ) dQ[3 * i + d] += v;
        if (dR) dR[3 * j + d] -= v;
      }
    }
  };
  one_way(X, nx, Y, x_nn, T(2) * g / static_cast<T>(nx), dX, dY);
  one_way(Y, ny, X, y_nn, T(2) * g / static_cast<T>(ny), dY, dX);
}

// The Chamfer term of a fit that moves points P by an affine map, X = A P + b (rigid, hinge,
// slider and box deformations are all such maps), against a fixed cloud Y, with its gradient
// chained to the map without forming per-point gradients:
//   value = weight * CD(X, Y),  dA += sum_i g_i P_i^T,  db += sum_i g_i,  g_i = dvalue/dX_i.
// P, X nx x 3 (X the moved P), Y ny x 3; x_nn (nx), y_nn (ny) local indices; dA 3 x 3
// row-major and db 3, both null for the value alone.
template <class T>
T chamfer_affine(const T* P, const T* X, int64_t nx, const T* Y, int64_t ny, const int32_t* x_nn, const int32_t* y_nn,
                 T weight, T* dA, T* db) {
  T sum_x = 0, sum_y = 0;
  const T cx = T(2) / T(nx) * weight, cy = T(2) / T(ny) * weight;
  // The sums run in locals: through dA and db every point's 12 updates would be loads and
  // stores (the compiler cannot rule out aliasing with P, X or Y). Same order of operations,
  // same bits.
  T a[9] = {}, c[3] = {};
  if (dA) std::copy(dA, dA + 9, a), std::copy(db, db + 3, c);
  auto add = [&](int64_t i, const T* d, T coef) {
    for (int r = 0; r < 3; ++r) {
      const T gr = coef * d[r];
      a[3 * r] += gr * P[3 * i], a[3 * r + 1] += gr * P[3 * i + 1], a[3 * r + 2] += gr * P[3 * i + 2];
      c[r] += gr;
    }
  };
  for (int64_t i = 0; i < nx; ++i) {
    const int64_t j = x_nn[i];
    const T d[3] = {X[3 * i] - Y[3 * j], X[3 * i + 1] - Y[3 * j + 1], X[3 * i + 2] - Y[3 * j + 2]};
    sum_x += d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if (dA) add(i, d, cx);
  }
  for (int64_t j = 0; j < ny; ++j) {
    const int64_t i = y_nn[j];
    const T d[3] = {X[3 * i] - Y[3 * j], X[3 * i + 1] - Y[3 * j + 1], X[3 * i + 2] - Y[3 * j + 2]};
    sum_y += d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    if (dA) add(i, d, cy);
  }
  if (dA) std::copy(a, a + 9, dA), std::copy(c, c + 3, db);
  return (sum_x / T(nx) + sum_y / T(ny)) * weight;
}

// ---------------------------------------------------------------------------------------
// One direction on prepared clouds, for callers that query the same clouds many times (the
// motion fits move a source every step against a fixed target). It runs the brute-force
// kernels of chamfer_forward. A NearestCloud is a cloud as structure of arrays, centred on a
// point the caller picks (the same point for both clouds of a query: centring keeps the
// kernels' |t|^2 - 2 q.t metric accurate), padded to whole SIMD blocks with points that
// never win.
//
// A cloud may also be put in space order (order_by_space): its points are stored so that each
// block of 16 consecutive slots lies in a small box, and set(i, ...) writes point i to its slot.
// nearest() then skips the target blocks whose box is farther from a query tile's box than every
// query's nearest found so far: the same answer, from the candidates that can win. The order is
// only where the points are stored; any order gives the same neighbours (on AVX2, up to which
// of two exactly tied points wins), so an order made from one pose of a moving cloud stays
// right (if less quick) as the cloud moves. A cloud with a non-finite point is not ordered.
struct NearestCloud {
  std::vector<float> x, y, z, n;  // centred coordinates and |p|^2 per slot; padding 0, 0, 0, +inf
  int64_t count = 0;              // real points; x.size() is count rounded up to a block
  std::vector<int32_t> index;     // space order: the caller's index of each slot (empty: identity)
  std::vector<int32_t> slot;      // space order: the slot of each caller's index
  // count points, each to be given by set(); the padding is filled here. A space order is
  // kept when count is unchanged, dropped otherwise.
  void resize(int64_t count);
  void set(int64_t i, float px, float py, float pz) {
    const size_t k = slot_of(i);
    x[k] = px, y[k] = py, z[k] = pz, n[k] = px * px + py * py + pz * pz;
  }
  // Where point i (a caller's index) is stored.
  size_t slot_of(int64_t i) const { return static_cast<size_t>(index.empty() ? i : slot[static_cast<size_t>(i)]); }
  // Puts the points set so far in space order (a median split along the longest side, down to
  // blocks of 16), keeping each point's caller index; a cloud of fewer than min_points stays
  // as it is: below 512 points the skipped blocks save less than the boxes cost
  // (BM_NearestBothWaysOrdered against BM_NearestBothWays, bench/RESULTS.md).
  void order_by_space(int64_t min_points = 512);
};

// nn[q] for each of Q's count points (caller indices): the caller index of its nearest real
// point of T (the smallest in a tie; with a space order on AVX2, the first slot in a tie),
// whatever the clouds' orders. nn has Q.count entries;
// T.count > 0. Single-threaded and reentrant: callers run pairs and directions in parallel.
void nearest(const NearestCloud& Q, const NearestCloud& T, int32_t* nn, ChamferIsa isa = ChamferIsa::Best);

// One pair on the calling thread, for callers that run many small pairs in parallel
// themselves (the grouping's rigid alignments): chamfer_forward's brute-force path step for
// step (the pair centred on the mean of both clouds in double, the same SIMD kernel, the exact
// distance of each chosen neighbour, the sum in double in index order), so value and indices
// are chamfer(X, Y, {Brute, isa})'s bit for bit, without its planning, workspace and thread
// dispatch. x_nn (#X) and y_nn (#Y) are resized; ws holds the two prepared clouds between calls.
float chamfer_pair(const Points& X, const Points& Y, std::vector<int32_t>& x_nn, std::vector<int32_t>& y_nn,
                   NearestCloud ws[2], ChamferIsa isa = ChamferIsa::Best);

// ---------------------------------------------------------------------------------------
// Templated scalar reference (O(#X #Y), direct differences, ties to the smallest index),
// usable with double for gradient checks and as the test oracle.
template <class T>
using PointsT = Eigen::Matrix<T, Eigen::Dynamic, 3, Eigen::RowMajor>;

// X #X x 3, Y #Y x 3, non-empty. Returns CD(X, Y); x_nn / y_nn (optional) get the indices.
template <class T>
T chamfer_reference(const PointsT<T>& X, const PointsT<T>& Y, std::vector<int32_t>* x_nn = nullptr,
                    std::vector<int32_t>* y_nn = nullptr) {
  auto nearest = [](const PointsT<T>& Q, const PointsT<T>& S, std::vector<int32_t>* nn) {
    T sum = 0;
    if (nn) nn->assign(static_cast<size_t>(Q.rows()), 0);
    for (Eigen::Index i = 0; i < Q.rows(); ++i) {
      T best = std::numeric_limits<T>::infinity();
      int32_t arg = 0;
      for (Eigen::Index j = 0; j < S.rows(); ++j) {
        const T d = (Q.row(i) - S.row(j)).squaredNorm();
        if (d < best) best = d, arg = static_cast<int32_t>(j);
      }
      sum += best;
      if (nn) (*nn)[static_cast<size_t>(i)] = arg;
    }
    return sum / static_cast<T>(Q.rows());
  };
  return nearest(X, Y, x_nn) + nearest(Y, X, y_nn);
}

// Accumulates g * dCD/dX into dX (#X x 3) and g * dCD/dY into dY (#Y x 3) for fixed indices.
// d/dx |x - y|^2 = 2 (x - y), d/dy = -2 (x - y).
template <class T>
void chamfer_reference_backward(const PointsT<T>& X, const PointsT<T>& Y, const std::vector<int32_t>& x_nn,
                                const std::vector<int32_t>& y_nn, T g, PointsT<T>& dX, PointsT<T>& dY) {
  const T wx = 2 * g / static_cast<T>(X.rows()), wy = 2 * g / static_cast<T>(Y.rows());
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const auto diff = (X.row(i) - Y.row(x_nn[static_cast<size_t>(i)])).eval();
    dX.row(i) += wx * diff;
    dY.row(x_nn[static_cast<size_t>(i)]) -= wx * diff;
  }
  for (Eigen::Index j = 0; j < Y.rows(); ++j) {
    const auto diff = (Y.row(j) - X.row(y_nn[static_cast<size_t>(j)])).eval();
    dY.row(j) += wy * diff;
    dX.row(y_nn[static_cast<size_t>(j)]) -= wy * diff;
  }
}

}  // namespace ukmd
