// §7 metrics against hand-computed cases.
#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "ukmd/pipeline/output/evaluate.h"

using namespace ukmd;
using namespace ukmd::pipeline;

TEST_CASE("axis error folds the sign") {
  CHECK(axis_error_deg({0, 1, 0}, {0, -1, 0}) == doctest::Approx(0).epsilon(1e-9));
  CHECK(axis_error_deg({1, 1, 0}, {0, 1, 0}) == doctest::Approx(45));
  CHECK(axis_error_deg({-1, 1, 0}, {0, -1, 0}) == doctest::Approx(45));
  CHECK(axis_error_deg({1, 0, 0}, {0, 0, 2}) == doctest::Approx(90));
}

TEST_CASE("pivot error is the distance to the GT axis line in % of the diagonal") {
  // GT axis +Y through (1, 0, 0); pivot (1, 5, 0.3): distance 0.3, diag 2 -> 15 %
  CHECK(pivot_error_pct({1, 5, 0.3}, {1, 0, 0}, {0, 2, 0}, 2.0) == doctest::Approx(15));
}

TEST_CASE("range IoU: plain, mirrored, wrapped, zero union") {
  const double pi = std::numbers::pi;
  CHECK(range_iou(MotionType::kTranslation, 0, 1, 0.5, 1.5, 1) == doctest::Approx(0.5 / 1.5));
  // mirrored: [-1, 0] against [0, 1] with a . g < 0 -> [0, 1]: IoU 1
  CHECK(range_iou(MotionType::kTranslation, -1, 0, 0, 1, -0.5) == doctest::Approx(1));
  // disjoint -> 0 (clipped)
  CHECK(range_iou(MotionType::kTranslation, 0, 1, 2, 3, 1) == 0);
  // hinge: hi 7 -> 7 mod 2pi = 0.717; GT [0, 10] clipped to [0, 2pi]
  CHECK(range_iou(MotionType::kRotation, 0, 7, 0, 10, 1) == doctest::Approx(std::fmod(7.0, 2 * pi) / (2 * pi)));
  bool zu = false;
  CHECK(range_iou(MotionType::kTranslation, 0, 0, 0, 0, 1, &zu) == 0);
  CHECK(zu);
}

TEST_CASE("evaluate_parts: type accuracy with and without static, metrics on correct movers") {
  std::vector<EvalPart> p(4);
  // 0: GT static, pred static (correct)
  p[0].gt = p[0].pred = MotionType::kStatic;
  // 1: GT hinge about +Y through the origin, pred hinge axis -Y, pivot 0.1 off, range [0, 1] vs GT [0, 2]
  p[1].gt = p[1].pred = MotionType::kRotation;
  p[1].gt_axis = {0, 1, 0};
  p[1].axis = {0, -1, 0};
  p[1].origin = {0.1, 0, 0};
  p[1].diag = 1;
  p[1].lo = -1, p[1].hi = 0;  // mirrored (a . g < 0) -> [0, 1]
  p[1].gt_min = 0, p[1].gt_max = 2;
  p[1].pose_offset = 1;  // rebased GT: [-1, 1]
  // 2: GT slider predicted static (wrong in both modes)
  p[2].gt = MotionType::kTranslation;
  p[2].pred = MotionType::kStatic;
  // 3: GT static predicted hinge (wrong; skipped without static)
  p[3].gt = MotionType::kStatic;
  p[3].pred = MotionType::kRotation;
  const Metrics a = evaluate_parts(p, true, false);
  CHECK(a.parts == 4);
  CHECK(a.type_acc == doctest::Approx(0.5));
  CHECK(a.moving_correct == 1);
  CHECK(a.axis_deg == doctest::Approx(0).epsilon(1e-9));
  CHECK(a.pivot_pct == doctest::Approx(10));
  CHECK(a.range_iou == doctest::Approx(0.5));
  const Metrics b = evaluate_parts(p, false, true);
  CHECK(b.parts == 2);
  CHECK(b.type_acc == doctest::Approx(0.5));
  CHECK(b.range_iou == doctest::Approx(0.5));  // [0, 1] vs rebased [-1, 1]
  // thresholds: 2 GT-moving parts, one right within 5 degrees; 1 GT hinge, pivot 10 % off
  CHECK(a.gt_moving == 2);
  CHECK(a.gt_hinges == 1);
  CHECK(a.axis_within_5 == doctest::Approx(0.5));
  CHECK(a.axis_within_10 == doctest::Approx(0.5));
  CHECK(a.pivot_within_10 == doctest::Approx(1.0));
  CHECK(a.pivot_within_25 == doctest::Approx(1.0));
}

TEST_CASE("evaluate_parts: threshold accuracies count each bound inclusively, over GT-moving parts") {
  std::vector<EvalPart> p(3);
  for (auto& x : p) x.gt = x.pred = MotionType::kRotation, x.gt_axis = {0, 1, 0}, x.diag = 1;
  const double d = std::numbers::pi / 180;
  p[0].axis = {std::sin(4 * d), std::cos(4 * d), 0};                                 // 4 degrees
  p[1].axis = {std::sin(8 * d), std::cos(8 * d), 0};                                 // 8 degrees
  p[2].axis = {std::sin(30 * d), std::cos(30 * d), 0};                               // 30 degrees
  p[0].origin = {0.05, 0, 0}, p[1].origin = {0.2, 0, 0}, p[2].origin = {0.5, 0, 0};  // 5, 20, 50 %
  const Metrics m = evaluate_parts(p, true, false);
  CHECK(m.axis_within_5 == doctest::Approx(1.0 / 3));
  CHECK(m.axis_within_10 == doctest::Approx(2.0 / 3));
  CHECK(m.pivot_within_10 == doctest::Approx(1.0 / 3));
  CHECK(m.pivot_within_25 == doctest::Approx(2.0 / 3));
  p[2].pred = MotionType::kTranslation;  // wrongly typed: still in the denominators
  const Metrics w = evaluate_parts(p, true, false);
  CHECK(w.axis_within_10 == doctest::Approx(2.0 / 3));
  CHECK(w.gt_moving == 3);
}

TEST_CASE("test_split: seeded, 40 % of the shapes, order-independent") {
  std::vector<std::string> ids;
  for (int i = 0; i < 10; ++i) ids.push_back("s" + std::to_string(i));
  const auto a = test_split(ids, 0.6, 7);
  CHECK(a.size() == 4);
  std::vector<std::string> rev(ids.rbegin(), ids.rend());
  CHECK(test_split(rev, 0.6, 7) == a);
  CHECK(paper_figures("Laptop")->axis_deg == doctest::Approx(0.02));
  CHECK_FALSE(paper_figures("Nope").has_value());
}

TEST_CASE("evaluate_parts: accuracy of the parts predicted moving above and below the trust line") {
  std::vector<EvalPart> p(5);
  for (auto& x : p) x.gt = x.pred = MotionType::kRotation, x.gt_axis = x.axis = {0, 1, 0};
  p[0].trust = 0.9, p[1].trust = 0.6;                 // trusted, right
  p[2].trust = 0.7, p[2].axis = {1, 0, 0};            // trusted, 90 degrees off
  p[3].trust = 0.2;                                   // below, right
  p[4].trust = 0.9, p[4].pred = MotionType::kStatic;  // static: not counted
  const Metrics m = evaluate_parts(p, true, false);
  CHECK(m.predicted_moving == 4);
  CHECK(m.trusted == 3);
  CHECK(m.trusted_acc == doctest::Approx(2.0 / 3));
  CHECK(m.untrusted_acc == doctest::Approx(1.0));
}

TEST_CASE("evaluate_parts: the exact range's IoU in each convention") {
  // A slider posed at s = 0.5 of its GT range [0, 1]: from this pose it moves [-0.5, 0.5].
  std::vector<EvalPart> p(2);
  for (auto& x : p) x.gt = x.pred = MotionType::kTranslation, x.gt_axis = x.axis = {0, 0, 1};
  p[0].gt_min = 0, p[0].gt_max = 1, p[0].pose_offset = 0.5;
  p[0].lo = -0.5, p[0].hi = 0.5;  // the exact answer
  p[1].gt_min = 0, p[1].gt_max = 1, p[1].pose_offset = 0;
  p[1].lo = 0, p[1].hi = 0.5;  // half of the exact answer, at rest
  const Metrics code = evaluate_parts(p, true, false);
  const Metrics reb = evaluate_parts(p, true, true);
  // code: the exact [-0.5, 0.5] against [0, 1] overlaps 0.5 of 1.5; the rest part's exact is 1
  CHECK(code.range_iou_exact == doctest::Approx((1.0 / 3 + 1.0) / 2));
  CHECK(code.range_iou == doctest::Approx((1.0 / 3 + 0.5) / 2));
  CHECK(reb.range_iou_exact == doctest::Approx(1.0));
  CHECK(reb.range_iou == doctest::Approx((1.0 + 0.5) / 2));
  // a wrongly typed part is in neither mean
  p[1].pred = MotionType::kRotation;
  CHECK(evaluate_parts(p, true, false).range_iou_exact == doctest::Approx(1.0 / 3));
}
