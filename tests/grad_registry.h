// Test-side registry of gradient-check cases. A case names the function, its inputs and
// the per-op options (step, tolerance); UKMD_GRAD_CASE registers it at static-init time in
// the test executable, and one test case per suite runs them all.
#pragma once

#include <string>
#include <vector>

#include "ukmd/autodiff/gradcheck.h"
#include "ukmd/engine/rng.h"

namespace ukmd::test {

struct GradCase {
  std::string name;
  ad::GradFunction f;
  std::vector<ad::GradInput> inputs;
  ad::GradCheckOptions opt = {};
};

inline std::vector<GradCase>& grad_cases() {
  static std::vector<GradCase> cases;
  return cases;
}

struct GradCaseRegistrar {
  explicit GradCaseRegistrar(GradCase c) { grad_cases().push_back(std::move(c)); }
};

// Uniform values in [lo, hi), seeded.
inline ad::GradInput rand_input(const ad::Shape& s, uint64_t seed, double lo = -1, double hi = 1,
                                bool needs_grad = true) {
  Rng rng(seed);
  ad::GradInput in{s, std::vector<double>(s.numel()), needs_grad};
  for (double& v : in.value) v = rng.uniform(lo, hi);
  return in;
}

}  // namespace ukmd::test

#define UKMD_GRAD_CAT2(a, b) a##b
#define UKMD_GRAD_CAT(a, b) UKMD_GRAD_CAT2(a, b)
#define UKMD_GRAD_CASE(...) \
  static ::ukmd::test::GradCaseRegistrar UKMD_GRAD_CAT(ukmd_grad_case_, __LINE__)(::ukmd::test::GradCase{__VA_ARGS__})
