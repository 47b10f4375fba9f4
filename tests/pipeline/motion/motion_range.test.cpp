// box_turns (motion_range.h): which hinge values count as turns of the part's box onto itself.
#include <doctest/doctest.h>

#include <numbers>
#include <vector>

#include "ukmd/pipeline/motion/motion_range.h"

using namespace ukmd::pipeline;

namespace {
constexpr float kQuarter = float(std::numbers::pi / 2), kHalf = float(std::numbers::pi);
bool turns(const std::vector<float>& q, const std::vector<float>& e, double tol = 0.1) {
  return box_turns(q, e, 50.0, tol);
}
}  // namespace

TEST_CASE("box turns: two valid quarter or half turns that are at least half of the turning targets") {
  const std::vector<float> ok(6, 10.0f);
  // every turning target at +-pi/2; targets near rest do not count either way
  CHECK(turns({kQuarter, -kQuarter + 0.05f, 0.0f, 0.02f, -0.01f, 0.0f}, ok));
  CHECK(turns({kHalf - 0.05f, -kHalf, 0.0f, 0.0f, 0.0f, 0.0f}, ok));
  CHECK(turns({kQuarter, -kHalf, 0.8f, 1.1f, 0.0f, 0.0f}, ok));  // 2 of 4 turning
  // not enough of them: one alone, or fewer than half of the turning targets
  CHECK_FALSE(turns({kQuarter, 0.8f, 1.2f, 0.0f, 0.0f, 0.0f}, ok));
  CHECK_FALSE(turns({kQuarter, -kQuarter, 0.8f, 1.1f, 0.5f, 0.0f}, ok));  // 2 of 5
  // a hinge whose targets sit at any angle
  CHECK_FALSE(turns({0.3f, 0.7f, 1.0f, -0.4f, 1.3f, 2.0f}, ok));
}

TEST_CASE("box turns: only valid targets count, the tolerance bounds the window, 0 is off") {
  const std::vector<float> q = {kQuarter, kQuarter, 0.9f};
  CHECK(turns(q, {10, 10, 10}));
  CHECK_FALSE(turns(q, {10, 50, 10}));  // 50 is not below the valid error
  CHECK(turns(q, {10, 10, 60}));        // an invalid turning target does not dilute them
  CHECK(turns({kQuarter + 0.09f, -kQuarter - 0.09f}, {1, 1}));
  CHECK_FALSE(turns({kQuarter + 0.11f, -kQuarter - 0.11f}, {1, 1}));
  CHECK(turns({kQuarter + 0.11f, -kQuarter - 0.11f}, {1, 1}, 0.15));
  CHECK_FALSE(turns(q, {10, 10, 10}, 0.0));
  CHECK_THROWS(box_turns(q, std::vector<float>{10, 10}, 50.0, 0.1));
}
