// What every fuzz target checks: a reader given any bytes either reads them or refuses them
// with an InputError that names the file it was given. Anything else is a finding: a crash or
// a sanitizer report (the build has AddressSanitizer and UBSan), an exception of another type
// escaping (std::terminate), a refusal that names no file, or an invariant a target checks
// on what was read (fuzz_assert).
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <vector>

#include "ukmd/engine/check.h"
#include "ukmd/nn/state_io.h"

namespace ukmd::fuzz {

inline void fuzz_assert(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "fuzz invariant broken: %s\n", what);
  std::abort();
}

// read() on the input; true when it read it, false when it refused it properly.
template <class F>
bool reads(const std::string& file, F&& read) {
  try {
    read();
    return true;
  } catch (const InputError& e) {
    fuzz_assert(std::string_view(e.what()).find(file) != std::string_view::npos, "a refusal names its file");
    return false;
  }
}

inline std::string_view text_of(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// The small model fuzz_state loads into and fuzz_seeds saves a seed of:
// fc.w [2, 3] (all 1), fc.b [3] (all 2), bn.mean [3] (all 0).
struct StateModel {
  std::vector<float> w = std::vector<float>(6, 1.0f), b = std::vector<float>(3, 2.0f),
                     mean = std::vector<float>(3, 0.0f);
  std::vector<nn::StateEntry<float>> entries() {
    ad::Shape sw, sb;
    sw.rank = 2, sw.dims[0] = 2, sw.dims[1] = 3;
    sb.rank = 1, sb.dims[0] = 3;
    return {{"fc.w", sw, w.data()}, {"fc.b", sb, b.data()}, {"bn.mean", sb, mean.data()}};
  }
};

}  // namespace ukmd::fuzz
