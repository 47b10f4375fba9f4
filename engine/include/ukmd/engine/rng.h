// Rng: the explicit seeded generator every random choice in ukmd takes by reference.
// A fixed algorithm (std::mt19937_64) with our own distributions, so that results do not
// depend on the standard library's distribution implementations.
#pragma once

#include <cstdint>
#include <random>

namespace ukmd {

class Rng {
 public:
  explicit Rng(uint64_t seed) : gen_(seed) {}
  uint64_t next_u64() { return gen_(); }
  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(gen_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [0, n), n > 0 (Lemire's multiply-shift, negligible bias for n << 2^64).
  uint64_t below(uint64_t n) {
    __extension__ using u128 = unsigned __int128;
    return static_cast<uint64_t>((static_cast<u128>(gen_()) * n) >> 64);
  }
  // Standard normal by Box-Muller (both values derived from two uniforms; one is kept).
  double normal();
  // A child generator for independent stream k (e.g. one per group, so thread count
  // does not change results).
  Rng split(uint64_t k) const;

 private:
  std::mt19937_64 gen_;
};

}  // namespace ukmd
