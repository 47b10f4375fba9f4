// §6.2 - §6.5 on hand-made inputs: iteration choice, type ties, static decision and overrides.
#include <doctest/doctest.h>

#include "ukmd/pipeline/resolve.h"

using namespace ukmd;
using namespace ukmd::pipeline;

TEST_CASE("choose_iteration skips it = 0 and keeps the earliest minimum") {
  std::vector<TypeAnnotation> a(4);
  const double loss[4] = {0.01, 0.5, 0.2, 0.2};
  for (int i = 0; i < 4; ++i) a[size_t(i)].iteration = i, a[size_t(i)].group_loss = loss[i];
  CHECK(choose_iteration(a, 1).iteration == 2);
  CHECK(choose_iteration(a, 0).iteration == 0);
  CHECK(choose_iteration(std::span<const TypeAnnotation>(a).first(1), 1).iteration == 0);  // fallback
}

TEST_CASE("choose_type: rotation wins ties, including 0 = 0") {
  TypeAnnotation r, t;
  CHECK(choose_type(r, t).type == MotionType::kRotation);
  t.range.confidence = 12;
  CHECK(choose_type(r, t).type == MotionType::kTranslation);
  CHECK(choose_type(r, t).confidence == 12);
  r.range.confidence = 12;
  CHECK(choose_type(r, t).type == MotionType::kRotation);
}

TEST_CASE("decide_static: C_base sigma > C_mov, overrides in order") {
  // Shape: part 0 body (base of 1 and 2), parts 1 and 2 doors moving against 0; part 0's own
  // joint moves it against part 1.
  std::vector<PartStaticInput> p(3);
  p[0] = {{0}, 1, 0.0, 0.5, 10.0};
  p[1] = {{1}, 0, 30.0, 0.2, 2.0};
  p[2] = {{2}, 0, 20.0, 0.2, 3.0};
  ResolveConfig cfg;
  cfg.forced_static = ForcedStatic::kNone;
  cfg.force_most_movable = cfg.force_most_static = false;
  auto d = decide_static(p, cfg);
  // part 0: M_mov = {0} -> C_mov = 0 + 3 = 3; M_base = {30, 20} -> 25 + 20 = 45; 45 * 0.5 > 3
  CHECK(d[0].c_mov == doctest::Approx(3));
  CHECK(d[0].c_base == doctest::Approx(45));
  CHECK(d[0].is_static);
  // part 1: C_mov = 30 + 3 = 33, C_base = 0 + 10 = 10 (base of joint 0); 10 * 0.2 < 33
  CHECK(d[1].c_mov == doctest::Approx(33));
  CHECK(d[1].c_base == doctest::Approx(10));
  CHECK_FALSE(d[1].is_static);
  // part 2: no joint has it as base -> C_base = 1e-13
  CHECK(d[2].c_base == doctest::Approx(1e-13));
  CHECK_FALSE(d[2].is_static);
  // Overrides: most static -> static; forced part 0 / largest area
  cfg.force_most_static = true;
  cfg.forced_static = ForcedStatic::kLargestArea;
  d = decide_static(p, cfg);
  CHECK(d[0].is_static);
  p[0].area = 1.0;  // now part 2 has the largest area
  d = decide_static(p, cfg);
  CHECK(d[2].is_static);
  cfg.forced_static = ForcedStatic::kPartZero;
  d = decide_static(p, cfg);
  CHECK(d[0].is_static);
}
