// GCC 12 reports -Wmaybe-uninitialized inside its own AVX-512 intrinsics (the
// _mm512_undefined_* pass-through operands, GCC bug 105593); it must be silenced before
// immintrin.h is first read, which Eigen does through chamfer.h.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "ukmd/engine/chamfer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <span>
#include <nanoflann.hpp>

#include "ukmd/engine/check.h"
#include "ukmd/engine/parallel.h"

#if defined(__AVX512F__) || defined(__AVX2__)
#include <immintrin.h>
#endif

namespace ukmd {

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int64_t kLanes = 16;           // AVX-512 float lanes
constexpr int64_t kQv = 4;               // query vectors per register tile (AVX-512 kernel)
constexpr int64_t kTile = kQv * kLanes;  // query points per work unit (one cost unit)
// targets per min-block of the AVX-512 kernel: one vector, so the re-scan per query (3 FMA and
// a compare) is as short as it can be; at 256 targets the re-scans of 32-blocks took 1/5 of
// the kernel (BM_NearestBothWays/256 5.28 -> 4.62 us), the extra block ends cost less
constexpr int64_t kBlock = 16;
constexpr int64_t kPad = kBlock;  // SoA length multiple: whole vectors and whole re-scan blocks

int64_t pad_to(int64_t n, int64_t m) { return (n + m - 1) / m * m; }

// The centre of a pair's SIMD clouds: the mean of both clouds (X then Y, in index order,
// summed in double), rounded to float.
std::array<float, 3> pair_centre(const float* xp, int64_t nx, const float* yp, int64_t ny) {
  double mu[3] = {0, 0, 0};
  for (const auto& [src, n] : {std::pair{xp, nx}, std::pair{yp, ny}})
    for (int64_t i = 0; i < n; ++i)
      for (int d = 0; d < 3; ++d) mu[d] += src[3 * i + d];
  return {static_cast<float>(mu[0] / double(nx + ny)), static_cast<float>(mu[1] / double(nx + ny)),
          static_cast<float>(mu[2] / double(nx + ny))};
}

// Exact squared distance of the chosen neighbour, from the raw coordinates: the float
// difference is exact for near points (Sterbenz), products and sum are exact-ish in double,
// so every path reports the same value for the same index.
inline float exact_sq_dist(const float* a, const float* b) {
  const double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
  return static_cast<float>(dx * dx + dy * dy + dz * dz);
}

// One cloud centred on its pair's mean, structure-of-arrays, padded to kPad with
// (0, 0, 0, |p|^2 = +inf) so that padding never wins a minimum.
struct Soa {
  const float* x;
  const float* y;
  const float* z;
  const float* n;  // |p - mu|^2 (+inf for padding)
  int64_t count;   // real points
  int64_t npad;
};

// The candidate metric of the SIMD kernels: |t|^2 - 2 q.t on centred coordinates (|q|^2 is
// the same for every target of a query, so it is left out), evaluated as
// fma(-2qx, tx, fma(-2qy, ty, fma(-2qz, tz, |t|^2))) in every kernel and re-scan, so that a
// re-scan reproduces a lane's value bit for bit.

// nanoflann over a contiguous slice of a Points array (no copy).
struct Slice {
  const float* p;
  size_t n;
  size_t kdtree_get_point_count() const { return n; }
  float kdtree_get_pt(size_t i, size_t d) const { return p[3 * i + d]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Slice>, Slice, 3, uint32_t>;

// Tree and the adaptor it references, kept together.
struct KdEntry {
  Slice slice;
  Tree tree;
  KdEntry(const float* p, size_t n) : slice{p, n}, tree(3, slice, nanoflann::KDTreeSingleIndexAdaptorParams(12)) {}
};

// 1-NN result set that breaks exact ties toward the smallest index (like the brute path).
// worstDist is nudged up one ulp because nanoflann only offers points with dist < worst.
struct NearestTieLow {
  float best = kInf;
  uint32_t arg = 0;
  bool found = false;
  bool addPoint(float d, uint32_t i) {
    if (d < best || (d == best && i < arg) || !found) best = d, arg = i, found = true;
    return true;
  }
  float worstDist() const { return found ? std::nextafter(best, kInf) : kInf; }
  bool full() const { return found; }
  size_t size() const { return found ? 1 : 0; }
};

enum class Kind : uint8_t { RowsXY, RowsYX, KdXY, KdYX };

// A run of equally priced work units (query tiles, or single queries for the KD path).
struct Segment {
  int64_t pair;
  Kind kind;
  int64_t units;
  int64_t unit_cost;
  int64_t cost_begin;
};

struct Task {
  int64_t seg;
  int64_t u0, u1;
};

ChamferIsa resolve_isa(ChamferIsa isa) {
#if defined(__AVX512F__)
  if (isa == ChamferIsa::Best || isa == ChamferIsa::Avx512) return ChamferIsa::Avx512;
#endif
#if defined(__AVX2__) && defined(__FMA__)
  if (isa == ChamferIsa::Best || isa == ChamferIsa::Avx2) return ChamferIsa::Avx2;
#endif
  (void)isa;
  return ChamferIsa::Scalar;
}

// ---------------------------------------------------------------------------------------
// Brute-force kernels. Each finds, for query tiles [t0, t1) of Q (kTile points each), the
// first (smallest) index of the minimum candidate value over T, writing nn[q] for the real
// queries. Each direction of a pair is its own pass: with queries in lanes a joint pass
// would need a horizontal (cross-lane) minimum per target for the column side, and two
// passes need no merge.

// nn (caller indices) from r, a kernel's answers on the slots: r[s] is the target slot nearest
// query slot s (qidx, tidx: the clouds' caller index per slot, null for identity).
[[maybe_unused]] void slots_to_callers(const std::vector<int32_t>& r, const int32_t* qidx, const int32_t* tidx,
                                       int32_t* nn) {
  for (size_t s = 0; s < r.size(); ++s) nn[qidx ? qidx[s] : s] = tidx ? tidx[r[s]] : r[s];
}

#if defined(__AVX512F__)
// One target (tx, ty, tz, |t|^2) against K query vectors (-2q per coordinate): the metric, into
// the running block minima bm (set, for the block's first target).
template <int K>
[[gnu::always_inline]] inline void candidate(const __m512 (&qx)[K], const __m512 (&qy)[K], const __m512 (&qz)[K],
                                             __m512 (&bm)[K], float tx, float ty, float tz, float tn, bool first) {
  const __m512 bx = _mm512_set1_ps(tx), by = _mm512_set1_ps(ty), bz = _mm512_set1_ps(tz), bn = _mm512_set1_ps(tn);
  for (int k = 0; k < K; ++k) {
    __m512 d = _mm512_fmadd_ps(qz[k], bz, bn);
    d = _mm512_fmadd_ps(qy[k], by, d);
    d = _mm512_fmadd_ps(qx[k], bx, d);
    bm[k] = first ? d : _mm512_min_ps(bm[k], d);
  }
}

template <int K>
[[gnu::always_inline]] inline void tile_avx512(const Soa& Q, const Soa& T, int64_t q0, int32_t* nn) {
  // local copies: the compiler cannot keep struct fields in registers across intrinsics
  const float *Tx = T.x, *Ty = T.y, *Tz = T.z, *Tn = T.n;
  const int64_t nt = T.count, nfull = nt / kBlock;
  const __m512 m2 = _mm512_set1_ps(-2.0f);
  __m512 qx[K], qy[K], qz[K], best[K], bm[K];
  __m512i bid[K];
  for (int k = 0; k < K; ++k) {
    qx[k] = _mm512_mul_ps(m2, _mm512_loadu_ps(Q.x + q0 + k * kLanes));
    qy[k] = _mm512_mul_ps(m2, _mm512_loadu_ps(Q.y + q0 + k * kLanes));
    qz[k] = _mm512_mul_ps(m2, _mm512_loadu_ps(Q.z + q0 + k * kLanes));
    best[k] = _mm512_set1_ps(kInf);
    bid[k] = _mm512_setzero_si512();
  }
  auto cand = [&](int64_t j, bool first) { candidate<K>(qx, qy, qz, bm, Tx[j], Ty[j], Tz[j], Tn[j], first); };
  auto block_end = [&](int64_t b) {
    const __m512i block_id = _mm512_set1_epi32(static_cast<int32_t>(b));
    for (int k = 0; k < K; ++k) {
      const __mmask16 m = _mm512_cmp_ps_mask(bm[k], best[k], _CMP_LT_OQ);
      best[k] = _mm512_mask_mov_ps(best[k], m, bm[k]);
      bid[k] = _mm512_mask_mov_epi32(bid[k], m, block_id);
    }
  };
  for (int64_t b = 0; b < nfull; ++b) {
    const int64_t j0 = b * kBlock;
    cand(j0, true);
    // fully unrolled: a short loop's exit mispredicts once per block
#pragma GCC unroll 16
    for (int64_t i = 1; i < kBlock; ++i) cand(j0 + i, false);
    block_end(b);
  }
  if (nfull * kBlock < nt) {
    cand(nfull * kBlock, true);
    for (int64_t j = nfull * kBlock + 1; j < nt; ++j) cand(j, false);
    block_end(nfull);
  }
  alignas(64) float bv[K * kLanes];
  alignas(64) int32_t bb[K * kLanes];
  for (int k = 0; k < K; ++k) {
    _mm512_store_ps(bv + k * kLanes, best[k]);
    _mm512_store_si512(bb + k * kLanes, bid[k]);
  }
  const int64_t nq = std::min<int64_t>(K * kLanes, Q.count - q0);
  for (int64_t l = 0; l < nq; ++l) {
    const int64_t q = q0 + l;
    // the winning block is whole vectors inside the padding (kPad = kBlock); padding is +inf
    // and only matches a non-finite minimum
    const int64_t at = int64_t{bb[l]} * kBlock;
    const __m512 sx = _mm512_set1_ps(-2.0f * Q.x[q]), sy = _mm512_set1_ps(-2.0f * Q.y[q]),
                 sz = _mm512_set1_ps(-2.0f * Q.z[q]), sm = _mm512_set1_ps(bv[l]);
    uint32_t hit = 0;
    for (int h = 0; h < kBlock / kLanes; ++h) {
      const int64_t o = at + h * kLanes;
      __m512 d = _mm512_fmadd_ps(sz, _mm512_loadu_ps(Tz + o), _mm512_loadu_ps(Tn + o));
      d = _mm512_fmadd_ps(sy, _mm512_loadu_ps(Ty + o), d);
      d = _mm512_fmadd_ps(sx, _mm512_loadu_ps(Tx + o), d);
      hit |= uint32_t{_mm512_cmp_ps_mask(d, sm, _CMP_EQ_OQ)} << (h * kLanes);
    }
    const int64_t arg = hit ? at + __builtin_ctz(hit) : nt;
    nn[q] = arg < nt ? static_cast<int32_t>(arg) : 0;  // 0 only for non-finite input
  }
}
static_assert(kBlock % kLanes == 0 && kBlock <= 2 * kLanes, "the re-scan reads whole vectors, 32 bits of hits");

[[gnu::noinline]] void brute_avx512(const Soa& Q, const Soa& T, int64_t t0, int64_t t1, int32_t* nn) {
  for (int64_t tile = t0; tile < t1; ++tile) {
    const int64_t q0 = tile * kTile;
    // the cloud's last tile uses only the query vectors it needs
    const int64_t nv = std::min<int64_t>(kQv, (Q.count - q0 + kLanes - 1) / kLanes);
    switch (nv) {
      case 4:
        tile_avx512<4>(Q, T, q0, nn);
        break;
      case 3:
        tile_avx512<3>(Q, T, q0, nn);
        break;
      case 2:
        tile_avx512<2>(Q, T, q0, nn);
        break;
      case 1:
        tile_avx512<1>(Q, T, q0, nn);
        break;
      default:
        break;
    }
  }
}
static_assert(kQv == 4, "brute_avx512 dispatches K = 1..4");

// Queries in lanes, targets broadcast: a tile of K x 16 queries keeps its -2q coordinates and
// per-lane minima in registers, each target costs 3 FMA + 1 min per query vector and its
// four scalars are broadcast loads (load ports, not the two vector ALU ports), and a lane's
// minimum is already its query's minimum (no horizontal reduction).
// The block trick: per lane a running minimum inside a block of kBlock targets (one op per
// candidate) and, at block end, (value, block id) of the first best block; the exact index is
// found afterwards by re-scanning only the winning block (one vector, targets in lanes)
// with the same fma sequence, so the values compare bit for bit.
// Horizontal minimum and maximum of the lanes in `m` (the others ignored): lane permutations
// with an explicit pass-through, not _mm512_reduce_*, whose undefined operands GCC 12 reports
// as uninitialised once link-time optimisation inlines them elsewhere.
template <bool kMax>
float lanes_extreme(__mmask16 m, __m512 v) {
  v = _mm512_mask_mov_ps(_mm512_set1_ps(kMax ? -kInf : kInf), m, v);
  for (const int s : {8, 4, 2, 1}) {
    const __m512i idx =
        _mm512_add_epi32(_mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15), _mm512_set1_epi32(s));
    const __m512 w = _mm512_mask_permutexvar_ps(v, 0xFFFF, _mm512_and_si512(idx, _mm512_set1_epi32(15)), v);
    v = kMax ? _mm512_max_ps(v, w) : _mm512_min_ps(v, w);
  }
  return _mm512_cvtss_f32(v);
}

// The space-ordered path (NearestCloud::order_by_space). Per query tile: the box of its real
// queries, and the squared gap D_b between that box and each target block's box. The nearest
// block is scanned first; then, in index order, each block whose D_b is at most r0 (the largest
// |q|^2 + best over the tile's real lanes after the first block, plus a rounding margin) and
// still within some real lane's |q|^2 + best as it stands. A skipped block's candidates lie at
// least D_b from every query, farther than each lane's best: none can win or tie. Blocks are
// scanned out of index order, so a lane that meets its best value again in another block (an
// exact tie) is settled by a re-scan of the blocks the tile scanned, to the smallest caller
// index, as the unordered path's order settles it. Clouds with a non-finite |p|^2 (an infinite,
// NaN or overflowing coordinate) are not pruned: the plain kernel runs on the slots.
struct BlockBounds {
  std::vector<float> lo[3], hi[3];  // per block of kBlock slots (real points); padded with empty boxes
  int64_t blocks = 0;
  float max_norm = 0;  // the largest |p|^2 over the real points
  bool finite = true;  // every real |p|^2 finite
  void build(const Soa& T) {
    blocks = (T.count + kBlock - 1) / kBlock;
    const auto np = static_cast<size_t>(pad_to(blocks, kLanes));
    const float* c[3] = {T.x, T.y, T.z};
    for (int a = 0; a < 3; ++a) lo[a].assign(np, kInf), hi[a].assign(np, -kInf);
    __m512 mx = _mm512_setzero_ps();
    for (int64_t b = 0; b < blocks; ++b) {  // one block is one vector of slots
      const int64_t left = T.count - b * kBlock;
      const __mmask16 real = left >= kLanes ? __mmask16(0xFFFF) : __mmask16((1u << left) - 1);
      for (int a = 0; a < 3; ++a) {
        const __m512 v = _mm512_loadu_ps(c[a] + b * kBlock);
        lo[a][size_t(b)] = lanes_extreme<false>(real, v), hi[a][size_t(b)] = lanes_extreme<true>(real, v);
      }
      const __m512 n = _mm512_loadu_ps(T.n + b * kBlock);
      finite = finite && _mm512_mask_cmp_ps_mask(real, n, _mm512_set1_ps(kInf), _CMP_LT_OQ) == real;
      mx = _mm512_mask_max_ps(mx, real, mx, n);
    }
    max_norm = lanes_extreme<true>(0xFFFF, mx);
  }
};

// The slot of the smallest caller index (tidx, or the slot when null) among the targets of
// `blocks` whose metric for query q is `value` (its minimum): one block (one vector) per step,
// the kernel's fma sequence, so the values compare bit for bit. Exact duplicates in a cloud
// make such ties common (a gathered subset may repeat points); a skipped block holds none.
int64_t smallest_tied(const Soa& Q, const Soa& T, int64_t q, float value, const int32_t* tidx,
                      std::span<const int32_t> blocks) {
  const __m512 sx = _mm512_set1_ps(-2.0f * Q.x[q]), sy = _mm512_set1_ps(-2.0f * Q.y[q]),
               sz = _mm512_set1_ps(-2.0f * Q.z[q]), sm = _mm512_set1_ps(value);
  int64_t arg = T.count;
  int64_t lowest = std::numeric_limits<int64_t>::max();
  for (const int32_t b : blocks) {
    const int64_t o = int64_t{b} * kBlock;
    __m512 d = _mm512_fmadd_ps(sz, _mm512_loadu_ps(T.z + o), _mm512_loadu_ps(T.n + o));
    d = _mm512_fmadd_ps(sy, _mm512_loadu_ps(T.y + o), d);
    d = _mm512_fmadd_ps(sx, _mm512_loadu_ps(T.x + o), d);
    for (uint32_t m = _mm512_cmp_ps_mask(d, sm, _CMP_EQ_OQ); m; m &= m - 1) {
      const int64_t j = o + __builtin_ctz(m);
      if (j >= T.count) break;  // padding
      const int64_t c = tidx ? int64_t{tidx[j]} : j;
      if (c < lowest) lowest = c, arg = j;
    }
  }
  return arg;
}

template <int K>
void tile_pruned(const Soa& Q, const Soa& T, const BlockBounds& BQ, const BlockBounds& B, float tol,
                 const int32_t* qidx, const int32_t* tidx, int64_t q0, int32_t* nn, std::vector<float>& D,
                 std::vector<int32_t>& seen) {
  const float *Tx = T.x, *Ty = T.y, *Tz = T.z, *Tn = T.n;
  const int64_t nt = T.count, nfull = nt / kBlock;
  const int64_t nq = std::min<int64_t>(K * kLanes, Q.count - q0);
  const __m512 m2 = _mm512_set1_ps(-2.0f);
  __m512 qx[K], qy[K], qz[K], qn[K], best[K], bm[K];
  __m512i bid[K];
  __mmask16 real[K], tie[K];
  float tlo[3] = {kInf, kInf, kInf}, thi[3] = {-kInf, -kInf, -kInf};
  for (int k = 0; k < K; ++k) {
    const int64_t left = nq - k * kLanes;
    real[k] = left >= kLanes ? __mmask16(0xFFFF) : __mmask16((1u << std::max<int64_t>(left, 0)) - 1);
    const __m512 x = _mm512_loadu_ps(Q.x + q0 + k * kLanes), y = _mm512_loadu_ps(Q.y + q0 + k * kLanes),
                 z = _mm512_loadu_ps(Q.z + q0 + k * kLanes);
    // the tile's box: the union of its query blocks' boxes (one block is one vector)
    const auto qb = static_cast<size_t>(q0 / kBlock + k);
    for (int a = 0; a < 3; ++a) tlo[a] = std::min(tlo[a], BQ.lo[a][qb]), thi[a] = std::max(thi[a], BQ.hi[a][qb]);
    qx[k] = _mm512_mul_ps(m2, x), qy[k] = _mm512_mul_ps(m2, y), qz[k] = _mm512_mul_ps(m2, z);
    qn[k] = _mm512_loadu_ps(Q.n + q0 + k * kLanes);
    best[k] = _mm512_set1_ps(kInf);
    bid[k] = _mm512_setzero_si512();
    tie[k] = 0;
  }
  // squared gap between the tile's box and each block's box
  const __m512 zero = _mm512_setzero_ps();
  const int64_t nbv = pad_to(B.blocks, kLanes);
  D.resize(static_cast<size_t>(nbv));
  for (int64_t b = 0; b < nbv; b += kLanes) {
    __m512 d = zero;
    for (int a = 0; a < 3; ++a) {
      const __m512 g =
          _mm512_max_ps(_mm512_max_ps(_mm512_sub_ps(_mm512_loadu_ps(B.lo[a].data() + b), _mm512_set1_ps(thi[a])),
                                      _mm512_sub_ps(_mm512_set1_ps(tlo[a]), _mm512_loadu_ps(B.hi[a].data() + b))),
                        zero);
      d = _mm512_fmadd_ps(g, g, d);
    }
    _mm512_storeu_ps(D.data() + b, d);
  }
  auto cand = [&](int64_t j, bool first) { candidate<K>(qx, qy, qz, bm, Tx[j], Ty[j], Tz[j], Tn[j], first); };
  int32_t* const seen_at = seen.data();  // one slot per block, sized by the caller
  int64_t nseen = 0;
  auto scan_block = [&](int64_t b) {
    seen_at[nseen++] = static_cast<int32_t>(b);  // a plain store: a push_back's call would spill the tile
    const int64_t j0 = b * kBlock;
    cand(j0, true);
    if (b < nfull) {
#pragma GCC unroll 16
      for (int64_t i = 1; i < kBlock; ++i) cand(j0 + i, false);
    } else {
      for (int64_t j = j0 + 1; j < nt; ++j) cand(j, false);
    }
    const __m512i block_id = _mm512_set1_epi32(static_cast<int32_t>(b));
    for (int k = 0; k < K; ++k) {
      tie[k] |= _mm512_cmp_ps_mask(bm[k], best[k], _CMP_EQ_OQ);
      const __mmask16 m = _mm512_cmp_ps_mask(bm[k], best[k], _CMP_LT_OQ);
      best[k] = _mm512_mask_mov_ps(best[k], m, bm[k]);
      bid[k] = _mm512_mask_mov_epi32(bid[k], m, block_id);
    }
  };
  // a block can still win when some real lane's |q|^2 + best reaches its gap
  const __m512 vtol = _mm512_set1_ps(tol);
  auto may_win = [&](float gap) {
    const __m512 g = _mm512_set1_ps(gap);
    __mmask16 any = 0;
    for (int k = 0; k < K; ++k)
      any |= _mm512_mask_cmp_ps_mask(real[k], _mm512_add_ps(_mm512_add_ps(best[k], qn[k]), vtol), g, _CMP_GE_OQ);
    return any != 0;
  };
  const int64_t first = std::min_element(D.begin(), D.begin() + B.blocks) - D.begin();
  scan_block(first);
  // the candidates after the first block, as a bit mask per 16 blocks (no branch per block)
  __m512 r = _mm512_set1_ps(-kInf);
  for (int k = 0; k < K; ++k) r = _mm512_mask_max_ps(r, real[k], r, _mm512_add_ps(best[k], qn[k]));
  const __m512 r0 = _mm512_add_ps(_mm512_set1_ps(lanes_extreme<true>(0xFFFF, r)), vtol);
  for (int64_t b0 = 0; b0 < B.blocks; b0 += kLanes) {
    const int64_t left = B.blocks - b0;  // the filler entries past the last block never count
    uint32_t m = _mm512_mask_cmp_ps_mask(left >= kLanes ? __mmask16(0xFFFF) : __mmask16((1u << left) - 1),
                                         _mm512_loadu_ps(D.data() + b0), r0, _CMP_LE_OQ);
    while (m) {
      const int64_t b = b0 + __builtin_ctz(m);
      m &= m - 1;
      if (b != first && may_win(D[static_cast<size_t>(b)])) scan_block(b);
    }
  }
  alignas(64) float bv[K * kLanes];
  alignas(64) int32_t bb[K * kLanes];
  for (int k = 0; k < K; ++k) {
    _mm512_store_ps(bv + k * kLanes, best[k]);
    _mm512_store_si512(bb + k * kLanes, bid[k]);
  }
  for (int64_t l = 0; l < nq; ++l) {
    const int64_t q = q0 + l;
    const int64_t at = int64_t{bb[l]} * kBlock;
    const __m512 sx = _mm512_set1_ps(-2.0f * Q.x[q]), sy = _mm512_set1_ps(-2.0f * Q.y[q]),
                 sz = _mm512_set1_ps(-2.0f * Q.z[q]), sm = _mm512_set1_ps(bv[l]);
    __m512 d = _mm512_fmadd_ps(sz, _mm512_loadu_ps(Tz + at), _mm512_loadu_ps(Tn + at));
    d = _mm512_fmadd_ps(sy, _mm512_loadu_ps(Ty + at), d);
    d = _mm512_fmadd_ps(sx, _mm512_loadu_ps(Tx + at), d);
    const uint32_t hit = _mm512_cmp_ps_mask(d, sm, _CMP_EQ_OQ);
    const bool tied = (tie[l / kLanes] >> (l % kLanes)) & 1u;
    int64_t arg = hit ? at + __builtin_ctz(hit) : nt;
    if (tied) {
      arg = smallest_tied(Q, T, q, bv[l], tidx, std::span<const int32_t>(seen_at, size_t(nseen)));
    } else if (__builtin_popcount(hit) > 1 && tidx && arg < nt) {  // duplicates inside the block
      for (uint32_t m = hit & (hit - 1); m; m &= m - 1)
        if (const int64_t j = at + __builtin_ctz(m); j < nt && tidx[j] < tidx[arg]) arg = j;
    }
    const int32_t w = arg < nt ? static_cast<int32_t>(arg) : 0;  // 0 only for non-finite input
    nn[qidx ? qidx[q] : q] = tidx ? tidx[w] : w;
  }
}
static_assert(kBlock == kLanes, "tile_pruned re-scans one vector per query");

void pruned_avx512(const Soa& Q, const Soa& T, const int32_t* qidx, const int32_t* tidx, int32_t* nn) {
  BlockBounds B, BQ;
  B.build(T);
  BQ.build(Q);
  if (!B.finite || !BQ.finite) {  // no bound holds: every block, in slot order
    std::vector<int32_t> r(static_cast<size_t>(Q.count));
    brute_avx512(Q, T, 0, pad_to(Q.count, kTile) / kTile, r.data());
    slots_to_callers(r, qidx, tidx, nn);
    return;
  }
  // rounding margin of the metric against the boxes' gap: a few ulps of (|q| + |t|)^2
  const float span = std::sqrt(BQ.max_norm) + std::sqrt(B.max_norm);
  const float tol = 1e-5f * span * span;
  std::vector<float> D;
  std::vector<int32_t> seen(static_cast<size_t>(B.blocks));  // the blocks a tile scanned
  // tiles of 32 queries: a smaller box than the plain kernel's 64 prunes more blocks
  // (BM_NearestBothWaysOrdered/1024 on a sheet: 31.2 / 30.2 / 35.2 us at 16 / 32 / 64)
  for (int64_t q0 = 0; q0 < Q.count; q0 += 2 * kLanes) {
    if (Q.count - q0 > kLanes) tile_pruned<2>(Q, T, BQ, B, tol, qidx, tidx, q0, nn, D, seen);
    else tile_pruned<1>(Q, T, BQ, B, tol, qidx, tidx, q0, nn, D, seen);
  }
}
#endif

#if defined(__AVX2__) && defined(__FMA__)
// Plain running (min, argmin) per lane, 8 lanes; a unit of kTile queries in sub-tiles of 4
// (16 ymm registers).
void brute_avx2(const Soa& Q, const Soa& T, int64_t t0, int64_t t1, int32_t* nn) {
  constexpr int kSub = 4;
  static_assert(kTile % kSub == 0);
  const float *Tx = T.x, *Ty = T.y, *Tz = T.z, *Tn = T.n;
  const int64_t nvec = T.npad / 8;
  const __m256 inf = _mm256_set1_ps(kInf);
  // the tile's end clamped to the padding (kPad, a multiple of kSub) of the last tile
  const int64_t qend = std::min(t1 * kTile, pad_to(Q.count, kSub));
  for (int64_t q0 = t0 * kTile; q0 < qend; q0 += kSub) {
    __m256 ax[kSub], ay[kSub], az[kSub], best[kSub], arg[kSub];
    for (int k = 0; k < kSub; ++k) {
      ax[k] = _mm256_set1_ps(-2.0f * Q.x[q0 + k]);
      ay[k] = _mm256_set1_ps(-2.0f * Q.y[q0 + k]);
      az[k] = _mm256_set1_ps(-2.0f * Q.z[q0 + k]);
      best[k] = inf;
      arg[k] = _mm256_setzero_ps();
    }
    // Indices are carried as floats (exact below 2^24 points per cloud).
    __m256 idx = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
    const __m256 step = _mm256_set1_ps(8.0f);
    for (int64_t v = 0; v < nvec; ++v) {
      const int64_t o = v * 8;
      const __m256 tx = _mm256_loadu_ps(Tx + o), ty = _mm256_loadu_ps(Ty + o), tz = _mm256_loadu_ps(Tz + o),
                   tn = _mm256_loadu_ps(Tn + o);
      for (int k = 0; k < kSub; ++k) {
        __m256 d = _mm256_fmadd_ps(az[k], tz, tn);
        d = _mm256_fmadd_ps(ay[k], ty, d);
        d = _mm256_fmadd_ps(ax[k], tx, d);
        const __m256 lt = _mm256_cmp_ps(d, best[k], _CMP_LT_OQ);
        best[k] = _mm256_blendv_ps(best[k], d, lt);
        arg[k] = _mm256_blendv_ps(arg[k], idx, lt);
      }
      idx = _mm256_add_ps(idx, step);
    }
    for (int k = 0; k < kSub; ++k) {
      const int64_t q = q0 + k;
      if (q >= Q.count) break;
      alignas(32) float bv[8], av[8];
      _mm256_store_ps(bv, best[k]);
      _mm256_store_ps(av, arg[k]);
      float m = kInf;
      int64_t a = 0;
      for (int l = 0; l < 8; ++l) {
        const auto al = static_cast<int64_t>(av[l]);
        if (bv[l] < m || (bv[l] == m && al < a)) m = bv[l], a = al;
      }
      nn[q] = a < T.count ? static_cast<int32_t>(a) : 0;
    }
  }
}
#endif

// The scalar twin and oracle of the SIMD kernels: direct differences on raw coordinates.
void brute_scalar(const float* Qraw, int64_t nq, const float* Traw, int64_t nt, int64_t t0, int64_t t1, int32_t* nn) {
  const int64_t q1 = std::min(nq, t1 * kTile);
  for (int64_t q = t0 * kTile; q < q1; ++q) {
    const float* a = Qraw + 3 * q;
    float best = kInf;
    int32_t arg = 0;
    for (int64_t j = 0; j < nt; ++j) {
      const float* b = Traw + 3 * j;
      const float dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
      const float d = dx * dx + dy * dy + dz * dz;
      if (d < best) best = d, arg = static_cast<int32_t>(j);
    }
    nn[q] = arg;
  }
}

int64_t soa_pad(int64_t n) { return pad_to(n, kPad); }
int64_t soa_floats(int64_t n) { return 4 * soa_pad(n); }

// The scalar twin on a NearestCloud: direct differences of the centred coordinates.
void nearest_scalar(const NearestCloud& Q, const NearestCloud& T, int32_t* nn) {
  for (size_t q = 0; q < size_t(Q.count); ++q) {
    float best = kInf;
    int32_t arg = 0;
    for (size_t j = 0; j < size_t(T.count); ++j) {
      const float dx = Q.x[q] - T.x[j], dy = Q.y[q] - T.y[j], dz = Q.z[q] - T.z[j];
      const float d = dx * dx + dy * dy + dz * dz;
      if (d < best) best = d, arg = static_cast<int32_t>(j);
    }
    nn[q] = arg;
  }
}

// Space-ordered clouds: the pruned AVX-512 kernel; AVX2 runs its brute force on the slots and
// maps them back (an exact tie goes to the first slot, not the smallest caller index); the
// scalar twin walks caller order through the slots (ties to the smallest caller index).
void nearest_ordered(const NearestCloud& Q, const NearestCloud& T, const int32_t* qidx, const int32_t* tidx,
                     int32_t* nn, ChamferIsa isa) {
  [[maybe_unused]] const auto soa = [](const NearestCloud& c) {
    return Soa{c.x.data(), c.y.data(), c.z.data(), c.n.data(), c.count, static_cast<int64_t>(c.x.size())};
  };
#if defined(__AVX512F__)
  if (isa == ChamferIsa::Avx512) {
    pruned_avx512(soa(Q), soa(T), qidx, tidx, nn);
    return;
  }
#endif
#if defined(__AVX2__) && defined(__FMA__)
  if (isa == ChamferIsa::Avx2) {
    std::vector<int32_t> r(static_cast<size_t>(Q.count));
    brute_avx2(soa(Q), soa(T), 0, pad_to(Q.count, kTile) / kTile, r.data());
    slots_to_callers(r, qidx, tidx, nn);
    return;
  }
#endif
  (void)isa, (void)qidx, (void)tidx;  // the scalar twin walks the slots through Q.slot and T.slot
  const auto at = [](const NearestCloud& c, int64_t i) {
    return c.slot.empty() ? size_t(i) : static_cast<size_t>(c.slot[static_cast<size_t>(i)]);
  };
  for (int64_t q = 0; q < Q.count; ++q) {
    const size_t s = at(Q, q);
    float best = kInf;
    int32_t arg = 0;
    for (int64_t j = 0; j < T.count; ++j) {
      const size_t u = at(T, j);
      const float dx = Q.x[s] - T.x[u], dy = Q.y[s] - T.y[u], dz = Q.z[s] - T.z[u];
      const float d = dx * dx + dy * dy + dz * dz;
      if (d < best) best = d, arg = static_cast<int32_t>(j);
    }
    nn[q] = arg;
  }
}

}  // namespace

void NearestCloud::resize(int64_t count_) {
  UKMD_CHECK(count_ >= 0, "[chamfer] NearestCloud: negative size");
  if (count_ != count) index.clear(), slot.clear();
  count = count_;
  const auto np = static_cast<size_t>(soa_pad(count));
  x.resize(np), y.resize(np), z.resize(np), n.resize(np);
  for (auto i = static_cast<size_t>(count); i < np; ++i) x[i] = y[i] = z[i] = 0.0f, n[i] = kInf;
}

void NearestCloud::order_by_space(int64_t min_points) {
  if (count < min_points) return;
  for (int64_t i = 0; i < count; ++i)  // a NaN has no place in an order (and inf no box)
    if (!(n[static_cast<size_t>(i)] < kInf)) return;
  const auto nc = static_cast<size_t>(count);
  std::vector<int32_t> perm(nc);  // new slot -> old slot
  std::iota(perm.begin(), perm.end(), 0);
  const std::vector<float>* c[3] = {&x, &y, &z};
  // median splits along the longest side; cuts at multiples of kBlock keep the blocks whole
  auto split = [&](auto&& self, size_t b, size_t e) -> void {
    if (e - b <= size_t(kBlock)) return;
    float lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf};
    for (size_t i = b; i < e; ++i)
      for (int a = 0; a < 3; ++a) {
        const float v = (*c[a])[static_cast<size_t>(perm[i])];
        lo[a] = std::min(lo[a], v), hi[a] = std::max(hi[a], v);
      }
    int ax = 0;
    for (int a = 1; a < 3; ++a)
      if (hi[a] - lo[a] > hi[ax] - lo[ax]) ax = a;
    const size_t m = b + std::max<size_t>(size_t(kBlock), (e - b) / 2 / size_t(kBlock) * size_t(kBlock));
    const std::vector<float>& v = *c[ax];
    std::nth_element(perm.begin() + long(b), perm.begin() + long(m), perm.begin() + long(e), [&](int32_t i, int32_t j) {
      const float a = v[static_cast<size_t>(i)], bb = v[static_cast<size_t>(j)];
      return a < bb || (a == bb && i < j);  // a total order: the same split on every machine
    });
    self(self, b, m), self(self, m, e);
  };
  split(split, 0, nc);
  std::vector<int32_t> caller(nc);
  std::vector<float> nx(x), ny(y), nz(z), nn(n);
  for (size_t k = 0; k < nc; ++k) {
    const auto o = static_cast<size_t>(perm[k]);
    caller[k] = index.empty() ? static_cast<int32_t>(o) : index[o];
    nx[k] = x[o], ny[k] = y[o], nz[k] = z[o], nn[k] = n[o];
  }
  x.swap(nx), y.swap(ny), z.swap(nz), n.swap(nn);
  index = std::move(caller);
  slot.assign(nc, 0);
  for (size_t k = 0; k < nc; ++k) slot[static_cast<size_t>(index[k])] = static_cast<int32_t>(k);
}

void nearest(const NearestCloud& Q, const NearestCloud& T, int32_t* nn, ChamferIsa isa) {
  UKMD_CHECK(T.count > 0, "[chamfer] nearest: empty target cloud");
  UKMD_CHECK(Q.x.size() == size_t(soa_pad(Q.count)) && T.x.size() == size_t(soa_pad(T.count)),
             "[chamfer] nearest: a cloud was not sized by NearestCloud::resize");
  const auto soa = [](const NearestCloud& c) {
    return Soa{c.x.data(), c.y.data(), c.z.data(), c.n.data(), c.count, static_cast<int64_t>(c.x.size())};
  };
  const int64_t tiles = pad_to(Q.count, kTile) / kTile;
  UKMD_CHECK(
      (Q.index.empty() || Q.index.size() == size_t(Q.count)) && (T.index.empty() || T.index.size() == size_t(T.count)),
      "[chamfer] nearest: a space order does not match its cloud's size");
  const int32_t* qidx = Q.index.empty() ? nullptr : Q.index.data();
  const int32_t* tidx = T.index.empty() ? nullptr : T.index.data();
  if (qidx || tidx) {
    nearest_ordered(Q, T, qidx, tidx, nn, resolve_isa(isa));
    return;
  }
  switch (resolve_isa(isa)) {
#if defined(__AVX512F__)
    case ChamferIsa::Avx512:
      brute_avx512(soa(Q), soa(T), 0, tiles, nn);
      return;
#endif
#if defined(__AVX2__) && defined(__FMA__)
    case ChamferIsa::Avx2:
      brute_avx2(soa(Q), soa(T), 0, tiles, nn);
      return;
#endif
    default:
      nearest_scalar(Q, T, nn);
      return;
  }
}

namespace {
// chamfer_pair's SIMD path: the pair centred as chamfer_forward's phase 1 centres it, then the
// kernel that chamfer_forward runs, per direction.
void centred_nearest(const Points& X, const Points& Y, std::vector<int32_t>& x_nn, std::vector<int32_t>& y_nn,
                     NearestCloud ws[2], ChamferIsa isa) {
  const std::array<float, 3> m = pair_centre(X.data(), X.rows(), Y.data(), Y.rows());
  const Points* clouds[2] = {&X, &Y};
  for (int c = 0; c < 2; ++c) {
    const Points& P = *clouds[c];
    ws[c].resize(P.rows());
    for (int64_t i = 0; i < P.rows(); ++i) ws[c].set(i, P(i, 0) - m[0], P(i, 1) - m[1], P(i, 2) - m[2]);
  }
  nearest(ws[0], ws[1], x_nn.data(), isa);
  nearest(ws[1], ws[0], y_nn.data(), isa);
}
}  // namespace

float chamfer_pair(const Points& X, const Points& Y, std::vector<int32_t>& x_nn, std::vector<int32_t>& y_nn,
                   NearestCloud ws[2], ChamferIsa isa) {
  const int64_t nx = X.rows(), ny = Y.rows();
  UKMD_CHECK(nx > 0 && ny > 0, "[chamfer] chamfer_pair: empty cloud");
  x_nn.resize(size_t(nx)), y_nn.resize(size_t(ny));
  if (resolve_isa(isa) == ChamferIsa::Scalar) {  // chamfer_forward's scalar path: raw coordinates
    brute_scalar(X.data(), nx, Y.data(), ny, 0, pad_to(nx, kTile) / kTile, x_nn.data());
    brute_scalar(Y.data(), ny, X.data(), nx, 0, pad_to(ny, kTile) / kTile, y_nn.data());
  } else {
    centred_nearest(X, Y, x_nn, y_nn, ws, isa);
  }
  double sx = 0, sy = 0;  // phase 3: exact distances, summed in double in index order
  for (int64_t i = 0; i < nx; ++i) sx += exact_sq_dist(X.data() + 3 * i, Y.data() + 3 * x_nn[size_t(i)]);
  for (int64_t j = 0; j < ny; ++j) sy += exact_sq_dist(Y.data() + 3 * j, X.data() + 3 * y_nn[size_t(j)]);
  return static_cast<float>(sx / double(nx) + sy / double(ny));
}

const char* chamfer_best_isa() {
  switch (resolve_isa(ChamferIsa::Best)) {
    case ChamferIsa::Avx512:
      return "avx512";
    case ChamferIsa::Avx2:
      return "avx2";
    default:
      return "scalar";
  }
}

struct ChamferWorkspace::Impl {
  std::vector<float> soa;
  std::vector<int64_t> x_soa, y_soa;  // per pair: start of the cloud's SoA (-1: none)
  std::vector<std::unique_ptr<KdEntry>> x_kd, y_kd;
  std::vector<Segment> segs;
  std::vector<Task> tasks;
  std::vector<int64_t> thread_task;  // tasks of thread t: [thread_task[t], thread_task[t+1])
};

ChamferWorkspace::ChamferWorkspace() : impl_(std::make_unique<Impl>()) {}
ChamferWorkspace::~ChamferWorkspace() = default;

namespace {

void check_offsets(std::span<const int64_t> off, int64_t rows, const char* name) {
  UKMD_CHECK(off.size() >= 2, "[chamfer] " << name << " offsets need #pairs+1 >= 2 entries");
  UKMD_CHECK_EQ(off.front(), int64_t{0}, "[chamfer] " << name << " offsets must start at 0");
  UKMD_CHECK_EQ(off.back(), rows, "[chamfer] " << name << " offsets must end at the row count");
  for (size_t p = 0; p + 1 < off.size(); ++p)
    UKMD_CHECK(off[p + 1] > off[p], "[chamfer] empty " << name << " cloud in pair " << p);
  UKMD_CHECK(off.back() < (int64_t{1} << 31), "[chamfer] too many points for int32 indices");
}

}  // namespace

void chamfer_forward(const Points& X, std::span<const int64_t> x_off, const Points& Y, std::span<const int64_t> y_off,
                     ChamferResult& out, const ChamferOptions& opt, ChamferWorkspace* ws_in) {
  check_offsets(x_off, X.rows(), "X");
  check_offsets(y_off, Y.rows(), "Y");
  UKMD_CHECK_EQ(x_off.size(), y_off.size(), "[chamfer] X and Y offsets disagree on #pairs");
  const auto npairs = static_cast<int64_t>(x_off.size()) - 1;
  std::unique_ptr<ChamferWorkspace> tmp;
  if (!ws_in) tmp = std::make_unique<ChamferWorkspace>(), ws_in = tmp.get();
  ChamferWorkspace::Impl& ws = ws_in->impl();
  const ChamferIsa isa = resolve_isa(opt.isa);

  out.value.assign(static_cast<size_t>(npairs), 0.0f);
  out.x_nn.resize(static_cast<size_t>(X.rows()));
  out.y_nn.resize(static_cast<size_t>(Y.rows()));
  out.x_sq_dist.resize(static_cast<size_t>(X.rows()));
  out.y_sq_dist.resize(static_cast<size_t>(Y.rows()));

  // Plan: per pair a kind per direction, SoA slots, segment costs. Deterministic and
  // independent of the thread count.
  auto use_kd = [&](int64_t nq, int64_t ntarget) {
    if (opt.path == ChamferPath::KdTree) return true;
    if (opt.path == ChamferPath::Brute) return false;
    return ntarget >= opt.kdtree_min_target && nq >= opt.kdtree_min_queries;
  };
  ws.x_soa.assign(static_cast<size_t>(npairs), -1);
  ws.y_soa.assign(static_cast<size_t>(npairs), -1);
  ws.x_kd.resize(static_cast<size_t>(npairs));
  ws.y_kd.resize(static_cast<size_t>(npairs));
  ws.segs.clear();
  const bool simd = isa != ChamferIsa::Scalar;
  int64_t soa_size = 0, cost = 0;
  bool any_kd = false;
  auto add_seg = [&](int64_t p, Kind k, int64_t units, int64_t unit_cost) {
    ws.segs.push_back({p, k, units, unit_cost, cost});
    cost += units * unit_cost;
  };
  for (int64_t p = 0; p < npairs; ++p) {
    const size_t sp = static_cast<size_t>(p);
    const int64_t nx = x_off[sp + 1] - x_off[sp], ny = y_off[sp + 1] - y_off[sp];
    const bool kd_xy = use_kd(nx, ny), kd_yx = use_kd(ny, nx);
    any_kd = any_kd || kd_xy || kd_yx;
    // SIMD kernels read both clouds of a brute direction as centred SoA.
    const bool soa = simd && !(kd_xy && kd_yx);
    if (soa) {
      ws.x_soa[sp] = soa_size, soa_size += soa_floats(nx);
      ws.y_soa[sp] = soa_size, soa_size += soa_floats(ny);
    }
    // Trees are rebuilt every call: the caller may have moved the points in place.
    ws.x_kd[sp].reset();
    ws.y_kd[sp].reset();
    const int64_t xt = pad_to(nx, kTile) / kTile, yt = pad_to(ny, kTile) / kTile;
    const auto log_cost = [](int64_t n) {
      return int64_t{32} * (1 + static_cast<int64_t>(std::log2(static_cast<double>(n))));
    };
    if (kd_xy) add_seg(p, Kind::KdXY, nx, log_cost(ny));
    else add_seg(p, Kind::RowsXY, xt, kTile * ny);
    if (kd_yx) add_seg(p, Kind::KdYX, ny, log_cost(nx));
    else add_seg(p, Kind::RowsYX, yt, kTile * nx);
  }
  ws.soa.resize(static_cast<size_t>(soa_size));

  // Phase 1, per pair: centred SoA (mean of X_p and Y_p in double) and KD-trees.
  parallel_for(
      0, npairs,
      [&](int64_t p) {
        const size_t sp = static_cast<size_t>(p);
        const float* xp = X.data() + 3 * x_off[sp];
        const float* yp = Y.data() + 3 * y_off[sp];
        const int64_t nx = x_off[sp + 1] - x_off[sp], ny = y_off[sp + 1] - y_off[sp];
        if (ws.x_soa[sp] >= 0) {
          const std::array<float, 3> m = pair_centre(xp, nx, yp, ny);
          auto fill = [&](const float* src, int64_t n, int64_t at) {
            const int64_t np = soa_pad(n);
            float* s = ws.soa.data() + at;
            for (int64_t i = 0; i < np; ++i) {
              if (i < n) {
                const float cx = src[3 * i] - m[0], cy = src[3 * i + 1] - m[1], cz = src[3 * i + 2] - m[2];
                s[i] = cx, s[np + i] = cy, s[2 * np + i] = cz;
                s[3 * np + i] = cx * cx + cy * cy + cz * cz;
              } else {
                s[i] = s[np + i] = s[2 * np + i] = 0.0f;
                s[3 * np + i] = kInf;
              }
            }
          };
          fill(xp, nx, ws.x_soa[sp]);
          fill(yp, ny, ws.y_soa[sp]);
        }
      },
      2);
  // KD-trees are built one per parallel item (a build is single-threaded); without any, the
  // loop is not entered: its fork and join cost microseconds, a share of one small pair's call.
  if (any_kd)
    parallel_for(
        0, 2 * npairs,
        [&](int64_t i) {
          const size_t sp = static_cast<size_t>(i / 2);
          const bool is_x = (i % 2) == 0;
          const int64_t nx = x_off[sp + 1] - x_off[sp], ny = y_off[sp + 1] - y_off[sp];
          if (is_x && use_kd(ny, nx))
            ws.x_kd[sp] = std::make_unique<KdEntry>(X.data() + 3 * x_off[sp], static_cast<size_t>(nx));
          if (!is_x && use_kd(nx, ny))
            ws.y_kd[sp] = std::make_unique<KdEntry>(Y.data() + 3 * y_off[sp], static_cast<size_t>(ny));
        },
        2);

  // Tasks: thread t gets the cost interval [C t / nt, C (t+1) / nt), cut at unit borders.
  // Which thread runs what changes nothing: every output slot is written from one task.
  int nt = num_threads();
  if (cost < (int64_t{1} << 16)) nt = 1;
  ws.tasks.clear();
  ws.thread_task.assign(static_cast<size_t>(nt) + 1, 0);
  for (int t = 0; t < nt; ++t) {
    const int64_t A = cost * t / nt, B = cost * (t + 1) / nt;
    auto it = std::upper_bound(ws.segs.begin(), ws.segs.end(), A,
                               [](int64_t a, const Segment& s) { return a < s.cost_begin; });
    if (it != ws.segs.begin()) --it;
    for (; it != ws.segs.end() && it->cost_begin < B; ++it) {
      const int64_t S = it->cost_begin, w = it->unit_cost;
      const int64_t u0 = std::max<int64_t>(0, (std::max(A, S) - S + w - 1) / w);
      const int64_t u1 = std::min(it->units, (std::min(B, S + it->units * w) - S + w - 1) / w);
      if (u0 >= u1) continue;
      ws.tasks.push_back({it - ws.segs.begin(), u0, u1});
    }
    ws.thread_task[static_cast<size_t>(t) + 1] = static_cast<int64_t>(ws.tasks.size());
  }

  auto soa_of = [&](int64_t at, int64_t n) {
    const int64_t np = soa_pad(n);
    const float* s = ws.soa.data() + at;
    return Soa{s, s + np, s + 2 * np, s + 3 * np, n, np};
  };

  // Phase 2: the nearest-neighbour work.
  parallel_for(0, nt, [&](int64_t t) {
    for (int64_t ti = ws.thread_task[static_cast<size_t>(t)]; ti < ws.thread_task[static_cast<size_t>(t) + 1]; ++ti) {
      const Task& task = ws.tasks[static_cast<size_t>(ti)];
      const Segment& seg = ws.segs[static_cast<size_t>(task.seg)];
      const size_t sp = static_cast<size_t>(seg.pair);
      const int64_t nx = x_off[sp + 1] - x_off[sp], ny = y_off[sp + 1] - y_off[sp];
      const float* xp = X.data() + 3 * x_off[sp];
      const float* yp = Y.data() + 3 * y_off[sp];
      int32_t* xnn = out.x_nn.data() + x_off[sp];
      int32_t* ynn = out.y_nn.data() + y_off[sp];
      float* xsd = out.x_sq_dist.data() + x_off[sp];
      float* ysd = out.y_sq_dist.data() + y_off[sp];
      const bool xy = seg.kind == Kind::RowsXY || seg.kind == Kind::KdXY;
      const float* qp = xy ? xp : yp;
      const float* tp = xy ? yp : xp;
      int32_t* nn = xy ? xnn : ynn;
      float* sd = xy ? xsd : ysd;
      const int64_t nq = xy ? nx : ny, ntg = xy ? ny : nx;
      int64_t q0 = task.u0 * kTile, q1 = std::min(nq, task.u1 * kTile);
      switch (seg.kind) {
        case Kind::KdXY:
        case Kind::KdYX: {
          const Tree& tree = (xy ? ws.y_kd[sp] : ws.x_kd[sp])->tree;
          q0 = task.u0, q1 = task.u1;
          for (int64_t q = q0; q < q1; ++q) {
            NearestTieLow rs;
            tree.findNeighbors(rs, qp + 3 * q, nanoflann::SearchParams());
            nn[q] = static_cast<int32_t>(rs.arg);
          }
          break;
        }
        case Kind::RowsXY:
        case Kind::RowsYX: {
#if defined(__AVX512F__)
          if (isa == ChamferIsa::Avx512) {
            const Soa sx = soa_of(ws.x_soa[sp], nx), sy = soa_of(ws.y_soa[sp], ny);
            brute_avx512(xy ? sx : sy, xy ? sy : sx, task.u0, task.u1, nn);
            break;
          }
#endif
#if defined(__AVX2__) && defined(__FMA__)
          if (isa == ChamferIsa::Avx2) {
            const Soa sx = soa_of(ws.x_soa[sp], nx), sy = soa_of(ws.y_soa[sp], ny);
            brute_avx2(xy ? sx : sy, xy ? sy : sx, task.u0, task.u1, nn);
            break;
          }
#endif
          brute_scalar(qp, nq, tp, ntg, task.u0, task.u1, nn);
          break;
        }
      }
      for (int64_t q = q0; q < q1; ++q) sd[q] = exact_sq_dist(qp + 3 * q, tp + 3 * nn[q]);
    }
  });

  // Phase 3, per pair: the value, summed in double in index order.
  parallel_for(
      0, npairs,
      [&](int64_t p) {
        const size_t sp = static_cast<size_t>(p);
        const int64_t nx = x_off[sp + 1] - x_off[sp], ny = y_off[sp + 1] - y_off[sp];
        double sx = 0, sy = 0;
        for (int64_t i = 0; i < nx; ++i) sx += out.x_sq_dist[static_cast<size_t>(x_off[sp] + i)];
        for (int64_t j = 0; j < ny; ++j) sy += out.y_sq_dist[static_cast<size_t>(y_off[sp] + j)];
        out.value[sp] = static_cast<float>(sx / double(nx) + sy / double(ny));
      },
      2);
}

void chamfer_backward(const Points& X, std::span<const int64_t> x_off, const Points& Y, std::span<const int64_t> y_off,
                      const ChamferResult& fwd, std::span<const float> g, Points* dX, Points* dY) {
  const auto npairs = static_cast<int64_t>(x_off.size()) - 1;
  UKMD_CHECK_EQ(static_cast<int64_t>(g.size()), npairs, "[chamfer] backward: one g per pair");
  UKMD_CHECK_EQ(static_cast<int64_t>(fwd.x_nn.size()), X.rows(), "[chamfer] backward: stale forward");
  UKMD_CHECK_EQ(static_cast<int64_t>(fwd.y_nn.size()), Y.rows(), "[chamfer] backward: stale forward");
  if (dX) UKMD_CHECK_EQ(dX->rows(), X.rows(), "[chamfer] backward: dX rows");
  if (dY) UKMD_CHECK_EQ(dY->rows(), Y.rows(), "[chamfer] backward: dY rows");
  // Parallel over pairs: a pair's scatter stays inside its own rows, one writer each.
  parallel_for(
      0, npairs,
      [&](int64_t p) {
        const size_t sp = static_cast<size_t>(p);
        const int64_t xo = x_off[sp], yo = y_off[sp];
        chamfer_scatter<float>(X.data() + 3 * xo, x_off[sp + 1] - xo, Y.data() + 3 * yo, y_off[sp + 1] - yo,
                               fwd.x_nn.data() + xo, fwd.y_nn.data() + yo, g[sp], dX ? dX->data() + 3 * xo : nullptr,
                               dY ? dY->data() + 3 * yo : nullptr);
      },
      2);
}

ChamferResult chamfer(const Points& X, const Points& Y, const ChamferOptions& opt) {
  const int64_t xo[2] = {0, X.rows()}, yo[2] = {0, Y.rows()};
  ChamferResult r;
  chamfer_forward(X, xo, Y, yo, r, opt);
  return r;
}

}  // namespace ukmd
