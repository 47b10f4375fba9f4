// Nearest neighbours for the motion loss's Chamfer terms (internal). Both clouds of a pair are
// kept as structure-of-arrays, centred on a fixed reference point and padded to 16 lanes with
// far-away points. One call answers one direction exactly by brute force: for 1024 x 1024 the
// register-tiled AVX-512 loop (64 queries in lanes x one broadcast target) beats any tree, and
// a pair's two directions are separate calls so that they can run on different threads.
// The candidate metric is |t|^2 - 2 q.t (+|q|^2 after the loop); the reported squared distance
// is recomputed exactly from the differences for the chosen index.
#pragma once

#include <cstdint>
#include <vector>

namespace ukmd::pipeline::detail {

struct SoaCloud {
  std::vector<float> x, y, z, n;  // centred coordinates and |p|^2, npad entries
  int n_real = 0, npad = 0;
  void resize(int count);          // sets n_real and npad, fills the padding
  void set(int i, float px, float py, float pz) {
    x[i] = px, y[i] = py, z[i] = pz, n[i] = px * px + py * py + pz * pz;
  }
};

// For each query q of Q (n_real of them): idx[q] = argmin_t |q - t|^2 over T's real points,
// sq[q] = that squared distance.
void nn_query(const SoaCloud& Q, const SoaCloud& T, int32_t* idx, float* sq);

}  // namespace ukmd::pipeline::detail
