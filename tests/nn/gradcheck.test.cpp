// Runs every gradient-check case registered in tests/nn and asserts that every op in
// nn::kOpNames was exercised by one of them.
#include <doctest/doctest.h>

#include <set>
#include <string>

#include "grad_registry.h"
#include "ukmd/nn/ops.h"

using namespace ukmd;

TEST_CASE("every nn op passes its gradient check in double") {
  std::set<std::string> seen;
  REQUIRE(!test::grad_cases().empty());
  for (const test::GradCase& c : test::grad_cases()) {
    CAPTURE(c.name);
    const ad::GradCheckResult r = ad::grad_check(c.f, c.inputs, c.opt);
    CHECK_MESSAGE(r.ok, c.name << ": " << r.message << " (checked " << r.checked << ", skipped " << r.skipped << ")");
    CHECK_MESSAGE(r.checked > r.skipped, c.name << ": too many kinks skipped (" << r.skipped << ")");
    seen.insert(r.ops.begin(), r.ops.end());
  }
  for (const char* op : nn::kOpNames) CHECK_MESSAGE(seen.count(op) == 1, "nn op without a gradient check: " << op);
}
