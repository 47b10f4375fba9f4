// Runs every registered gradient-check case and asserts that every op in kOpNames was
// exercised by one of them.
#include <doctest/doctest.h>

#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>

#include "grad_registry.h"
#include "ukmd/autodiff/ops.h"

using namespace ukmd;

TEST_CASE("every autodiff op passes its gradient check in double") {
  std::set<std::string> seen;
  REQUIRE(!test::grad_cases().empty());
  for (const test::GradCase& c : test::grad_cases()) {
    const ad::GradCheckResult r = ad::grad_check(c.f, c.inputs, c.opt);
    CHECK_MESSAGE(r.ok, c.name << ": " << r.message << " (checked " << r.checked << ", skipped " << r.skipped << ")");
    seen.insert(r.ops.begin(), r.ops.end());
  }
  for (const char* op : ad::kOpNames)
    CHECK_MESSAGE(seen.count(op) == 1, "op without a gradient check: " << std::string(op));
}

TEST_CASE("OPS.md, the op reference, lists exactly the ops of kOpNames") {
  std::ifstream in(std::string(UKMD_SOURCE_DIR) + "/autodiff/OPS.md");
  REQUIRE(in.good());
  std::stringstream text;
  text << in.rdbuf();
  std::set<std::string> listed;
  const std::string body = text.str();
  const std::regex row(R"(\n\| `([a-z0-9_]+)` \|)");
  for (auto it = std::sregex_iterator(body.begin(), body.end(), row); it != std::sregex_iterator(); ++it)
    listed.insert((*it)[1]);
  const std::set<std::string> names(std::begin(ad::kOpNames), std::end(ad::kOpNames));
  for (const std::string& n : names) CHECK_MESSAGE(listed.count(n) == 1, "op missing from OPS.md: " << n);
  for (const std::string& n : listed) CHECK_MESSAGE(names.count(n) == 1, "OPS.md lists an unknown op: " << n);
}

TEST_CASE("the harness catches a wrong gradient") {
  // A deliberately broken backward: y = x^2 computed as x*x, but treated as constant in x
  // for one factor by routing it through a constant copy.
  ad::GradFunction bad = [](ad::Tape<double>& t, std::span<const ad::Var<double>> x) {
    ad::Var<double> frozen = t.constant(x[0].shape(), x[0].data());
    return ad::mul(x[0], frozen);
  };
  const ad::GradCheckResult r = ad::grad_check(bad, {test::rand_input({5}, 3)});
  CHECK_FALSE(r.ok);
  CHECK(r.max_error > 0.1);
}

TEST_CASE("kinks are skipped, not failed") {
  ad::GradFunction f = [](ad::Tape<double>&, std::span<const ad::Var<double>> x) { return ad::abs(x[0]); };
  ad::GradInput in{{3}, {0.0, 0.5, -0.5}, true};
  const ad::GradCheckResult r = ad::grad_check(f, {in});
  CHECK(r.ok);
  CHECK(r.skipped == 1);
  CHECK(r.checked == 2);
}
