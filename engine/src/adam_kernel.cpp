#include "ukmd/engine/adam_kernel.h"

#include <cmath>

#include "ukmd/engine/parallel.h"

namespace ukmd {
namespace {

constexpr int64_t kParallelMin = 1 << 16;

template <class T>
void adam_impl(T* __restrict p, T* __restrict m, T* __restrict v, const T* __restrict g, int64_t n,
               const AdamCoefficients& c) {
  const T b1 = T(c.beta1), b2 = T(c.beta2), eps = T(c.eps);
  const T one_b1 = T(1 - c.beta1), one_b2 = T(1 - c.beta2);
  const double bc1 = 1 - std::pow(c.beta1, double(c.step));
  const double bc2 = 1 - std::pow(c.beta2, double(c.step));
  const T step_size = T(c.lr / bc1);
  const T inv_sqrt_bc2 = T(1 / std::sqrt(bc2));
  parallel_chunks(
      0, n,
      [&](int64_t lo, int64_t hi, int) {
#pragma omp simd
        for (int64_t i = lo; i < hi; ++i) {
          const T gi = g[i];
          const T mi = b1 * m[i] + one_b1 * gi;
          const T vi = b2 * v[i] + one_b2 * gi * gi;
          m[i] = mi;
          v[i] = vi;
          p[i] -= step_size * mi / (std::sqrt(vi) * inv_sqrt_bc2 + eps);
        }
      },
      kParallelMin);
}

template <class T>
void sgd_impl(T* __restrict p, T* __restrict buf, const T* __restrict g, int64_t n, double lr, double momentum) {
  const T a = T(lr), mu = T(momentum);
  parallel_chunks(
      0, n,
      [&](int64_t lo, int64_t hi, int) {
        if (buf && momentum != 0) {
#pragma omp simd
          for (int64_t i = lo; i < hi; ++i) {
            buf[i] = mu * buf[i] + g[i];
            p[i] -= a * buf[i];
          }
        } else {
#pragma omp simd
          for (int64_t i = lo; i < hi; ++i) p[i] -= a * g[i];
        }
      },
      kParallelMin);
}

}  // namespace

void adam_update(float* p, float* m, float* v, const float* g, int64_t n, const AdamCoefficients& c) {
  adam_impl(p, m, v, g, n, c);
}
void adam_update(double* p, double* m, double* v, const double* g, int64_t n, const AdamCoefficients& c) {
  adam_impl(p, m, v, g, n, c);
}
void sgd_update(float* p, float* buf, const float* g, int64_t n, double lr, double momentum) {
  sgd_impl(p, buf, g, n, lr, momentum);
}
void sgd_update(double* p, double* buf, const double* g, int64_t n, double lr, double momentum) {
  sgd_impl(p, buf, g, n, lr, momentum);
}

}  // namespace ukmd
