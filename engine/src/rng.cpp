#include "ukmd/engine/rng.h"

#include <cmath>

namespace ukmd {

double Rng::normal() {
  double u1 = uniform();
  while (u1 <= 0.0) u1 = uniform();
  const double u2 = uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
}

Rng Rng::split(uint64_t k) const {
  // SplitMix64 of (state sample, k): decorrelates child streams from the parent and each other.
  std::mt19937_64 copy = gen_;
  uint64_t z = copy() + 0x9E3779B97F4A7C15ull * (k + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return Rng(z ^ (z >> 31));
}

}  // namespace ukmd
