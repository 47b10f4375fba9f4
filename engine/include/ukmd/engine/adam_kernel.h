// The Adam and SGD update kernels over flat parameter vectors, PyTorch's semantics:
//   m <- b1 m + (1 - b1) g,   v <- b2 v + (1 - b2) g^2,
//   p <- p - (lr / (1 - b1^t)) m / (sqrt(v) / sqrt(1 - b2^t) + eps).
// Memory-bound (7 streams of n values per step), so the loop is one fused pass, vectorised
// by the compiler and split into one contiguous chunk per thread above a size threshold.
#pragma once

#include <cstdint>

namespace ukmd {

struct AdamCoefficients {
  double lr, beta1, beta2, eps;
  int64_t step;  // t >= 1, the step being taken
};

// p, m, v: n values updated in place; g: n gradients.
void adam_update(float* p, float* m, float* v, const float* g, int64_t n, const AdamCoefficients& c);
void adam_update(double* p, double* m, double* v, const double* g, int64_t n, const AdamCoefficients& c);

// p <- p - lr (g + momentum-buffer); buf may be null when momentum == 0.
void sgd_update(float* p, float* buf, const float* g, int64_t n, double lr, double momentum);
void sgd_update(double* p, double* buf, const double* g, int64_t n, double lr, double momentum);

}  // namespace ukmd
