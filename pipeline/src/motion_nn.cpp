#include "motion_nn.h"

#include <limits>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace ukmd::pipeline::detail {

namespace {
constexpr int kLanes = 16;
constexpr float kFar = 1e15f;  // padding coordinate: |pad|^2 ~ 3e30 never wins, stays finite
}  // namespace

void SoaCloud::resize(int count) {
  n_real = count;
  npad = (count + kLanes - 1) / kLanes * kLanes;
  x.assign(npad, kFar), y.assign(npad, kFar), z.assign(npad, kFar);
  n.assign(npad, 3 * kFar * kFar);
}

namespace {

inline float exact_sq(const SoaCloud& A, int i, const SoaCloud& B, int j) {
  const float dx = A.x[i] - B.x[j], dy = A.y[i] - B.y[j], dz = A.z[i] - B.z[j];
  return dx * dx + dy * dy + dz * dz;
}

// Scalar twin (and the tail of nothing: npad is a multiple of 16, so the SIMD path has none).
[[maybe_unused]] void nn_query_scalar(const SoaCloud& Q, const SoaCloud& T, int32_t* idx, float* sq) {
  for (int i = 0; i < Q.n_real; ++i) {
    float best = std::numeric_limits<float>::infinity();
    int arg = 0;
    const float qx = -2 * Q.x[i], qy = -2 * Q.y[i], qz = -2 * Q.z[i];
    for (int j = 0; j < T.n_real; ++j) {
      const float d = qx * T.x[j] + qy * T.y[j] + qz * T.z[j] + T.n[j];
      if (d < best) best = d, arg = j;
    }
    idx[i] = arg;
    sq[i] = exact_sq(Q, i, T, arg);
  }
}

}  // namespace

void nn_query(const SoaCloud& Q, const SoaCloud& T, int32_t* idx, float* sq) {
#if defined(__AVX512F__)
  constexpr int kTile = 4;  // query vectors per register tile
  const __m512 m2 = _mm512_set1_ps(-2.0f);
  alignas(64) float bestbuf[kTile * kLanes];
  alignas(64) int32_t argbuf[kTile * kLanes];
  for (int q0 = 0; q0 < Q.npad; q0 += kTile * kLanes) {
    const int nv = std::min(kTile, (Q.npad - q0) / kLanes);
    __m512 qx[kTile], qy[kTile], qz[kTile], best[kTile];
    __m512i arg[kTile];
    for (int v = 0; v < kTile; ++v) {
      const int o = q0 + std::min(v, nv - 1) * kLanes;  // unused slots repeat the last vector
      qx[v] = _mm512_mul_ps(m2, _mm512_loadu_ps(&Q.x[o]));
      qy[v] = _mm512_mul_ps(m2, _mm512_loadu_ps(&Q.y[o]));
      qz[v] = _mm512_mul_ps(m2, _mm512_loadu_ps(&Q.z[o]));
      best[v] = _mm512_set1_ps(std::numeric_limits<float>::infinity());
      arg[v] = _mm512_setzero_si512();
    }
    const float *tx = T.x.data(), *ty = T.y.data(), *tz = T.z.data(), *tn = T.n.data();
    for (int j = 0; j < T.n_real; ++j) {
      const __m512 bx = _mm512_set1_ps(tx[j]), by = _mm512_set1_ps(ty[j]),
                   bz = _mm512_set1_ps(tz[j]), bn = _mm512_set1_ps(tn[j]);
      const __m512i bj = _mm512_set1_epi32(j);
#define UKMD_NN_STEP(v)                                                                   \
  {                                                                                       \
    const __m512 d = _mm512_fmadd_ps(qx[v], bx, _mm512_fmadd_ps(qy[v], by, _mm512_fmadd_ps(qz[v], bz, bn))); \
    const __mmask16 m = _mm512_cmp_ps_mask(d, best[v], _CMP_LT_OQ);                      \
    best[v] = _mm512_mask_mov_ps(best[v], m, d);                                          \
    arg[v] = _mm512_mask_mov_epi32(arg[v], m, bj);                                        \
  }
      UKMD_NN_STEP(0) UKMD_NN_STEP(1) UKMD_NN_STEP(2) UKMD_NN_STEP(3)
#undef UKMD_NN_STEP
    }
    for (int v = 0; v < nv; ++v) {
      _mm512_store_ps(bestbuf + v * kLanes, best[v]);
      _mm512_store_si512(reinterpret_cast<__m512i*>(argbuf + v * kLanes), arg[v]);
    }
    const int end = std::min(Q.n_real, q0 + nv * kLanes);
    for (int i = q0; i < end; ++i) {
      const int a = argbuf[i - q0];
      idx[i] = a;
      sq[i] = exact_sq(Q, i, T, a);
    }
  }
#else
  nn_query_scalar(Q, T, idx, sq);
#endif
}

}  // namespace ukmd::pipeline::detail
