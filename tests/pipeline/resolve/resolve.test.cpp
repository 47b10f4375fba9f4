// §6.2 - §6.5 on hand-made inputs: iteration choice, type ties, static decision and overrides.
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <numbers>

#include "ukmd/pipeline/load/pose.h"
#include "ukmd/engine/box.h"
#include "ukmd/pipeline/resolve/resolve.h"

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

TEST_CASE("choose_iteration by validation: the better half of the errors, not E_g") {
  std::vector<TypeAnnotation> a(3);
  for (int i = 0; i < 3; ++i) a[size_t(i)].iteration = i;
  a[0].group_loss = 0.01, a[0].errors = {40, 30, 9, 50};   // better half {9, 30}: 19.5
  a[1].group_loss = 0.02, a[1].errors = {10, 12, 90, 99};  // {10, 12}: 11, the two bad ones ignored
  a[2].group_loss = 0.03, a[2].errors = {11, 11, 11, 11};  // 11: a tie, the earlier wins
  CHECK(choose_iteration(a, 0, IterationChoice::kGroupLoss).iteration == 0);
  CHECK(choose_iteration(a, 0, IterationChoice::kValidationHalf).iteration == 1);
  a[2].errors = {11, 10.5f, 80, 80};
  CHECK(choose_iteration(a, 0, IterationChoice::kValidationHalf).iteration == 2);
  a[2].errors.clear();  // no validation: E_g (0.03) against 19.5 and 11
  CHECK(choose_iteration(a, 2, IterationChoice::kValidationHalf).iteration == 2);
}

TEST_CASE("choose_iteration passes over marked iterations unless every candidate is marked") {
  std::vector<TypeAnnotation> a(3);
  for (int i = 0; i < 3; ++i) a[size_t(i)].iteration = i;
  a[0].errors = {30, 30}, a[1].errors = {10, 10}, a[2].errors = {20, 20};
  const auto how = IterationChoice::kValidationHalf;
  CHECK(choose_iteration(a, 0, how, {false, true, false}).iteration == 2);
  CHECK(choose_iteration(a, 0, how, {false, true, true}).iteration == 0);
  CHECK(choose_iteration(a, 0, how, {true, true, true}).iteration == 1);   // all marked: the best
  CHECK(choose_iteration(a, 1, how, {false, true, true}).iteration == 1);  // it >= 1 all marked
  CHECK(choose_iteration(a, 0, how, {false, true}).iteration == 2);        // unlisted: not marked
  CHECK(choose_iteration(a, 0, how, {}).iteration == 1);
}

TEST_CASE("choose_joint: the type from the best iterations, the hinge from the best without box turns") {
  const float q = 1.5707964f;
  std::vector<TypeAnnotation> rot(2), tra(1);
  rot[0].iteration = 0, rot[0].values = {q, -q, q, -q}, rot[0].errors = {10, 10, 10, 10};
  rot[1].iteration = 1, rot[1].values = {0.3f, 0.6f, 0.9f, 1.2f}, rot[1].errors = {30, 30, 30, 30};
  tra[0].iteration = 0, tra[0].values = {0.1f, 0.2f, 0.3f, 0.4f}, tra[0].errors = {20, 20, 20, 20};
  const TypePrior pr{0.001, 3.14159265}, pt{0.001, 1.0};
  ResolveConfig cfg;  // box_turn_tolerance 0.1
  JointDecision d = choose_joint(rot, tra, cfg, pr, pt);
  // it 0 (best quarter 10 - (pi - pi/2) = 8.4) beats the slider (20 - 0.9 = 19.1), though
  // it 1 alone (30 - (pi - 1.2) = 28.1) would not; its axis is not the one reported
  CHECK(d.type == MotionType::kRotation);
  CHECK(d.rotation->iteration == 1);
  CHECK(d.translation == &tra[0]);
  cfg.box_turn_tolerance = 0;
  d = choose_joint(rot, tra, cfg, pr, pt);
  CHECK(d.type == MotionType::kRotation);
  CHECK(d.rotation->iteration == 0);
  cfg.box_turn_tolerance = 0.1;
  rot[1].values = {q, q, 0.2f, -q};  // both box turns: the best of them
  CHECK(choose_joint(rot, tra, cfg, pr, pt).rotation->iteration == 0);
}

TEST_CASE("best_quarter: one price for the local translation of both types") {
  // A drawer's cluster: its targets are drawers of other cabinets at rest, each needing the
  // same local translation |l| = 0.4 from either type. The fits price it 0.0025 (hinge) and
  // 0.005 (slider), which leaves the hinge ahead; at one price the slider's better
  // reconstruction decides. Best quarter of 4 targets: the best one.
  TypeAnnotation r, t;
  r.values = {0, 0, 0, 0}, r.errors = {26, 25, 27, 28}, r.local = {0.4f, 0.4f, 0.4f, 0.4f};
  t.values = {0, 0, 0, 0}, t.errors = {24, 23.4f, 25, 26}, t.local = r.local;
  const double pi = 3.14159265358979;
  TypePrior pr{0.001, pi}, pt{0.001, 1.0};  // as fitted (type_local_weight < 0)
  ResolveConfig cfg;
  CHECK(best_quarter(r, pr) == doctest::Approx(25 - pi));
  CHECK(best_quarter(t, pt) == doctest::Approx(23.4 - 1));
  CHECK(choose_type(r, t, cfg, pr, pt).type == MotionType::kRotation);
  pr.local = 0.0025 - 0.0025, pt.local = 0.005 - 0.0025;  // type_local_weight 0.0025
  CHECK(best_quarter(r, pr) == doctest::Approx(25 - pi));
  CHECK(best_quarter(t, pt) == doctest::Approx(23.4 - 1 - 1.0));
  CHECK(choose_type(r, t, cfg, pr, pt).type == MotionType::kTranslation);
  t.local.clear();  // a checkpoint from before |l| was recorded: no local term
  CHECK(best_quarter(t, pt) == doctest::Approx(23.4 - 1));
}

TEST_CASE("choose_type with a stricter type valid error") {
  // Both types explain all 6 targets under 50; the hinge's values spread over more bins,
  // so [C]'s rule picks it, but only the slider explains them well.
  TypeAnnotation r, t;
  r.values = {-0.6f, -0.4f, -0.2f, 0.2f, 0.4f, 0.6f};
  r.errors = {30, 25, 35, 28, 40, 33};
  t.values = {-0.04f, -0.04f, 0.0f, 0.0f, 0.04f, 0.04f};
  t.errors = {4, 6, 3, 5, 30, 7};
  ResolveConfig cfg;
  r.range = motion_range(MotionType::kRotation, r.values, r.errors, cfg.range);
  t.range = motion_range(MotionType::kTranslation, t.values, t.errors, cfg.range);
  REQUIRE(r.range.confidence > t.range.confidence);  // 2*6 + 6 bins against 2*6 + 3 bins
  cfg.type_choice = TypeChoice::kConfidence;
  CHECK(choose_type(r, t, cfg).type == MotionType::kRotation);
  cfg.type_choice = TypeChoice::kStrictConfidence;
  cfg.type_valid_error = 10;  // the slider keeps 5 valid in 3 bins (13), the hinge none (0)
  const JointDecision d = choose_type(r, t, cfg);
  CHECK(d.type == MotionType::kTranslation);
  CHECK(d.confidence == r.range.confidence);  // C* stays max(C_rot, C_trans) at 50
  // Neither type under 10: [C]'s rule decides.
  t.errors = {20, 20, 20, 20, 20, 20};
  CHECK(choose_type(r, t, cfg).type == MotionType::kRotation);
}

TEST_CASE("choose_type: rotation wins ties, including 0 = 0") {
  TypeAnnotation r, t;
  ResolveConfig paper;
  paper.type_choice = TypeChoice::kConfidence;
  CHECK(choose_type(r, t, paper).type == MotionType::kRotation);
  t.range.confidence = 12;
  CHECK(choose_type(r, t, paper).type == MotionType::kTranslation);
  CHECK(choose_type(r, t, paper).confidence == 12);
  r.range.confidence = 12;
  CHECK(choose_type(r, t, paper).type == MotionType::kRotation);
  ResolveConfig counts;
  counts.type_choice = TypeChoice::kStrictCount;
  CHECK(choose_type(r, t, counts).type == MotionType::kRotation);  // 0 = 0
}

TEST_CASE("choose_type by count: the type with more validation errors below type_valid_error") {
  // The hinge explains 4 members closely with nearly equal values (one bin: confidence 0 at
  // 10); the slider explains 3, spread over 3 bins (confidence 9 at 10).
  TypeAnnotation r, t;
  r.values = {0.01f, 0.02f, 0.0f, 0.01f, 1.0f, 2.0f};
  r.errors = {4, 5, 6, 7, 60, 70};
  t.values = {0.0f, 0.1f, 0.2f, 0.3f, 0.4f, 0.5f};
  t.errors = {8, 9, 9.5f, 30, 40, 45};
  ResolveConfig cfg;
  cfg.type_choice = TypeChoice::kStrictCount;  // type_valid_error 10
  r.range = motion_range(MotionType::kRotation, r.values, r.errors, cfg.range);
  t.range = motion_range(MotionType::kTranslation, t.values, t.errors, cfg.range);
  CHECK(choose_type(r, t, cfg).type == MotionType::kRotation);  // 4 against 3
  cfg.type_choice = TypeChoice::kStrictConfidence;
  CHECK(choose_type(r, t, cfg).type == MotionType::kTranslation);  // confidences 0 against 9
  cfg.type_choice = TypeChoice::kStrictCount;
  t.errors = {8, 9, 9.5f, 9.9f, 9.9f, 45};  // 5 against 4
  CHECK(choose_type(r, t, cfg).type == MotionType::kTranslation);
  r.errors[4] = 9;  // 5 against 5: rotation wins the tie
  CHECK(choose_type(r, t, cfg).type == MotionType::kRotation);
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
  cfg.force_static_needs_root = false;  // no part is labelled a root here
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

TEST_CASE("decide_static: ground contact decides a two-part shape's static part") {
  // Parts 0 and 1 are each other's base with equal joint confidences (one relative motion):
  // part 0 is larger, part 1 touches the bottom of the shape.
  std::vector<PartStaticInput> p(2);
  p[0] = {{0}, 1, 30.0, 0.4, 1.0, false};
  p[1] = {{1}, 0, 30.0, 0.3, 1.0, true};
  ResolveConfig cfg;
  cfg.root_static_weight = 1;  // [C]: the larger part is the static one
  cfg.two_part_root_static = false;
  auto d = decide_static(p, cfg);
  CHECK(d[0].is_static);
  CHECK_FALSE(d[1].is_static);
  // C_mov 33, C_base 40: static scores 40/33 0.4 = 0.485 against 40/33 0.3 2 = 0.727.
  cfg.root_static_weight = 2;
  d = decide_static(p, cfg);
  CHECK(d[1].static_score == doctest::Approx(40.0 / 33.0 * 0.3 * 2));
  CHECK(d[0].movable == doctest::Approx(33.0 / 40.0 / 0.4 * 2));
  CHECK(d[1].is_static);
  CHECK_FALSE(d[0].is_static);
}

TEST_CASE("decide_static: of two parts, the one the shape stands on is static, after the overrides") {
  // Faucet 991: a switch (no valid target) and the frame it turns on, which stands on the
  // floor; the frame's own joint "turns" it onto other faucets' frames (rotation confidence 9).
  std::vector<PartStaticInput> p(2);
  p[0] = {{0}, 1, 0.0, 0.26, 1.0, false};  // switch: C_mov 3, C_base 9 + 10
  p[1] = {{1}, 0, 9.0, 0.51, 2.0, true};   // frame: C_mov 12, C_base 10
  ResolveConfig cfg;
  cfg.two_part_root_static = false;
  auto d = decide_static(p, cfg);
  CHECK(d[0].is_static);  // by the scores (19/3 0.26 against 10/12 0.51 2) and both overrides
  CHECK_FALSE(d[1].is_static);
  cfg.two_part_root_static = true;
  d = decide_static(p, cfg);
  CHECK_FALSE(d[0].is_static);
  CHECK(d[1].is_static);
  // The forced-static part comes after it ([C]: part 0, whatever the rule said).
  cfg.forced_static = ForcedStatic::kPartZero;
  d = decide_static(p, cfg);
  CHECK(d[0].is_static);
  CHECK(d[1].is_static);
  cfg.forced_static = ForcedStatic::kNone;
  // Both on the floor, or a third part: the scores and overrides decide, as before.
  p[0].root = true;
  d = decide_static(p, cfg);
  CHECK(d[0].is_static);
  CHECK_FALSE(d[1].is_static);
  p[0].root = false;
  p.push_back({{2}, 1, 0.0, 0.1, 0.5, false});
  cfg.two_part_root_static = false;
  const auto three_off = decide_static(p, cfg);
  cfg.two_part_root_static = true;
  d = decide_static(p, cfg);
  for (size_t j = 0; j < 3; ++j) CHECK(d[j].is_static == three_off[j].is_static);
}

TEST_CASE("frame_axis: an axis within the tolerance of a frame axis takes it, its sense kept") {
  const double deg = std::numbers::pi / 180.0;
  auto tilted = [&](const Vec3d& a, const Vec3d& toward, double degrees) {
    return Vec3f((a * std::cos(degrees * deg) + toward * std::sin(degrees * deg)).cast<float>());
  };
  const Vec3f near_x = tilted(-Vec3d::UnitX(), Vec3d::UnitY(), 0.3);  // a sampled box's tilt
  CHECK((frame_axis(near_x, 0.0, 0.5) - Vec3f(-1, 0, 0)).norm() < 1e-6f);
  CHECK((frame_axis(near_x, 0.0, 0.2) - near_x).norm() == 0.0f);  // beyond the tolerance
  CHECK((frame_axis(near_x, 0.0, 0.0) - near_x).norm() == 0.0f);  // 0: off
  const Vec3f near_y = tilted(Vec3d::UnitY(), Vec3d::UnitZ(), 0.4);
  CHECK((frame_axis(near_y, 0.0, 0.5) - Vec3f(0, 1, 0)).norm() < 1e-6f);
  // A shape turned about up (§1.5): its horizontal frame axes turn with it; world X is not one.
  const double up = 0.6;
  const Vec3d fx = rotation_about(Vec3d::UnitY(), up) * Vec3d::UnitX();
  const Vec3f near_fx = tilted(fx, Vec3d::UnitY(), 0.3);
  CHECK((frame_axis(near_fx, up, 0.5).cast<double>() - fx).norm() < 1e-6);
  CHECK((frame_axis(near_x, up, 0.5) - near_x).norm() == 0.0f);
}

// resolve.slider_upright_degrees: a direction pitched off an axis of the part's Y-aligned box
// (a box turned about up) takes that axis within the tolerance, its sense kept.
TEST_CASE("nearest_axis_within: a pitched direction takes the upright box axis within the tolerance") {
  const double deg = std::numbers::pi / 180.0;
  const Mat3d R = rotation_about(Vec3d::UnitY(), 0.5);
  const std::array<Vec3d, 3> box = {R * Vec3d::UnitX(), Vec3d::UnitY(), R * Vec3d::UnitZ()};
  const auto pitched = [&](const Vec3d& a, double degrees) {
    return Vec3f((a * std::cos(degrees * deg) + Vec3d::UnitY() * std::sin(degrees * deg)).cast<float>());
  };
  const Vec3f six = pitched(-box[2], 6.0);  // a drawer's handle pitched its box by 6 degrees
  CHECK((nearest_axis_within(six, box, 10.0).cast<double>() + box[2]).norm() < 1e-6);
  CHECK(nearest_axis_within(six, box, 5.0) == six);  // beyond the tolerance
  CHECK(nearest_axis_within(six, box, 0.0) == six);  // 0: off
  const Vec3f steep = pitched(box[0], 24.0);         // a part that slides at a pitch of its own
  CHECK(nearest_axis_within(steep, box, 10.0) == steep);
  CHECK((nearest_axis_within(pitched(box[0], 85.0), box, 10.0).cast<double>() - box[1]).norm() < 1e-6);
  // frame_axis is the same over the frame axes.
  CHECK(frame_axis(six, 0.5, 10.0) == nearest_axis_within(six, box, 10.0));
  // upright_box_axis: over the Y-aligned box of a cloud, a slab turned by 0.5 about up.
  Points slab(8, 3);
  for (int i = 0; i < 8; ++i)
    slab.row(i) = (R * Vec3d(i & 1 ? 2.0 : -2.0, i & 2 ? 0.5 : -0.5, i & 4 ? 1.0 : -1.0)).cast<float>().transpose();
  const Box ybox = y_aligned_box(slab);
  CHECK((upright_box_axis(six, ybox, 10.0).cast<double>() + box[2]).norm() < 1e-5);
  CHECK(upright_box_axis(six, ybox, 5.0) == six);
  CHECK(upright_box_axis(steep, ybox, 10.0) == steep);
}

// resolve.flat_slider_ratio: a slide along a flat part's normal by more than its thickness
// leaves its face (a door pulled off); in its plane, by less than its thickness (a button), or
// for a part not flat, it does not.
TEST_CASE("slides_off_face: along the normal of a flat part by more than its thickness") {
  const double deg = std::numbers::pi / 180.0;
  Box door;  // 1.0 wide, 0.8 tall, 0.04 thick, turned about up as a door posed open
  door.R = rotation_about(Vec3d::UnitY(), 0.7).cast<float>();
  door.c = Vec3f(0.2f, 0.5f, -0.1f);
  door.z = Vec3f(0.5f, 0.4f, 0.02f);
  const Vec3f normal = door.R.col(2), edge = door.R.col(0), up = door.R.col(1);
  CHECK(slides_off_face(normal, 0.0, 1.0, door, 0.5));
  CHECK(slides_off_face(-normal, -0.3, 0.2, door, 0.5));    // either sense
  CHECK_FALSE(slides_off_face(edge, 0.0, 1.0, door, 0.5));  // in its plane
  CHECK_FALSE(slides_off_face(up, 0.0, 1.0, door, 0.5));
  CHECK_FALSE(slides_off_face(normal, -0.01, 0.02, door, 0.5));  // a button's travel
  CHECK_FALSE(slides_off_face(normal, 0.0, 1.0, door, 0.0));     // 0: off
  const auto toward = [&](const Vec3f& a, const Vec3f& b, double degrees) {
    return Vec3f(a * float(std::cos(degrees * deg)) + b * float(std::sin(degrees * deg)));
  };
  CHECK(slides_off_face(toward(normal, edge, 40.0), 0.0, 1.0, door, 0.5));        // nearest the normal
  CHECK_FALSE(slides_off_face(toward(normal, edge, 50.0), 0.0, 1.0, door, 0.5));  // nearest the edge
  Box block = door;  // thick: 0.3 of 0.4 exceeds half the middle extent
  block.z = Vec3f(0.5f, 0.4f, 0.3f);
  CHECK_FALSE(slides_off_face(normal, 0.0, 1.0, block, 0.5));
  CHECK(slides_off_face(normal, 0.0, 1.0, block, 0.8));
}

// The type rule's slider turned into a hinge: a flat door pulled off along its normal, a
// turntable slid sideways; neither without a hinge that explains a target, nor when off.
TEST_CASE("slider_turn: off its face, sideways for a symmetric part, only with a hinge's evidence") {
  Box door;  // 1.0 wide, 0.8 tall, 0.04 thick; columns X, Y, Z
  door.R = Eigen::Matrix3f::Identity();
  door.c = Vec3f::Zero();
  door.z = Vec3f(0.5f, 0.4f, 0.02f);
  TypeAnnotation r, t;
  r.range.confidence = 9;
  t.axis = Vec3f(0, 0, 1), t.range.lo = 0, t.range.hi = 1.2;
  JointDecision d{MotionType::kTranslation, 12, &r, &t};
  ResolveConfig cfg;
  CHECK(slider_turn(d, door, -1, cfg) == SliderTurn::kOffFace);
  t.axis = Vec3f(1, 0, 0);  // in its plane: stays, unless the part is symmetric about another axis
  CHECK(slider_turn(d, door, -1, cfg) == SliderTurn::kNone);
  Box disc = door;  // a turntable: round about Y (its box's column 1), slid along X
  disc.z = Vec3f(0.3f, 0.01f, 0.3f);
  CHECK(slider_turn(d, disc, 1, cfg) == SliderTurn::kSideways);
  t.axis = Vec3f(0, 1, 0), t.range.hi = 0.015;  // along its axis by less than its thickness (a button)
  CHECK(slider_turn(d, disc, 1, cfg) == SliderTurn::kNone);
  t.range.hi = 1.2;  // by more: pulled off its face
  CHECK(slider_turn(d, disc, 1, cfg) == SliderTurn::kOffFace);
  t.axis = Vec3f(1, 0, 0);
  ResolveConfig off = cfg;
  off.symmetric_slider_turns = false;
  CHECK(slider_turn(d, disc, 1, off) == SliderTurn::kNone);
  off = cfg;
  off.symmetric_hinge_axis = false;  // the symmetry axis serves hinges only with this
  CHECK(slider_turn(d, disc, 1, off) == SliderTurn::kNone);
  r.range.confidence = 0;  // no valid target of the hinge: its axis would be arbitrary
  CHECK(slider_turn(d, disc, 1, cfg) == SliderTurn::kNone);
  t.axis = Vec3f(0, 0, 1);
  CHECK(slider_turn(d, door, -1, cfg) == SliderTurn::kNone);
  r.range.confidence = 9;
  d.type = MotionType::kRotation;  // only the rule's sliders
  CHECK(slider_turn(d, door, -1, cfg) == SliderTurn::kNone);
  d.type = MotionType::kTranslation;
  off = cfg;
  off.flat_slider_ratio = 0;
  CHECK(slider_turn(d, door, -1, off) == SliderTurn::kNone);
}

TEST_CASE("supporting_roots: the roots whose footprint spans the base, every root at share 0") {
  const std::vector<bool> root = {true, true, false, true};
  const std::vector<double> foot = {0.8, 0.03, 0.0, 0.5};  // a carcass, a door's edge, a lid, a side
  CHECK(supporting_roots(root, foot, 0.3) == std::vector<bool>{true, false, false, true});
  CHECK(supporting_roots(root, foot, 0.7) == std::vector<bool>{true, false, false, false});
  CHECK(supporting_roots(root, foot, 0.0) == root);
  // No root with a footprint (every one meets the floor along a line): every root.
  CHECK(supporting_roots(root, std::vector<double>(4, 0.0), 0.3) == root);
  CHECK_THROWS_AS(supporting_roots(root, std::vector<double>(3, 0.0), 0.3), std::invalid_argument);
}

TEST_CASE("decide_static: a door posed to the floor beside its carcass, with and without support") {
  // Both touch the floor; the carcass moving about the door reconstructs its targets better
  // (a two-part shape's two joints describe one motion), as in StorageFurniture 45621.
  std::vector<PartStaticInput> p(2);
  p[0] = {{0}, 1, 29.0, 0.368, 1.0, true};  // door
  p[1] = {{1}, 0, 43.0, 0.552, 2.0, true};  // carcass
  ResolveConfig cfg;
  auto d = decide_static(p, cfg);
  CHECK(d[0].is_static);  // both roots: the confidences decide, wrongly
  CHECK_FALSE(d[1].is_static);
  const auto support = supporting_roots({true, true}, std::vector<double>{0.03, 0.89}, cfg.support_footprint);
  for (size_t j = 0; j < 2; ++j) p[j].root = support[j];
  d = decide_static(p, cfg);
  CHECK_FALSE(d[0].is_static);
  CHECK(d[1].is_static);
}

TEST_CASE("decide_static: a shape with no part on the ground keeps every part moving") {
  // Two switches, each the other's base, with no evidence (confidence 0): the body they
  // turn on was not kept (Faucet 811). Equal scores: override 2 holds one of them still.
  std::vector<PartStaticInput> p(2);
  p[0] = {{0}, 1, 0.0, 0.114, 1.0, false};
  p[1] = {{1}, 0, 0.0, 0.114, 1.0, false};
  ResolveConfig cfg;
  cfg.force_static_needs_root = false;  // [C]
  auto d = decide_static(p, cfg);
  CHECK(d[0].is_static != d[1].is_static);
  cfg.force_static_needs_root = true;
  d = decide_static(p, cfg);
  CHECK_FALSE(d[0].is_static);
  CHECK_FALSE(d[1].is_static);
  // A part on the ground: the override holds again (here the root, by root_static_weight).
  p[1].root = true;
  d = decide_static(p, cfg);
  CHECK_FALSE(d[0].is_static);
  CHECK(d[1].is_static);
}

TEST_CASE("joint_trust: agreement over iterations, type margin, fit") {
  std::vector<TypeAnnotation> rot(3), tra(3);
  for (int i = 0; i < 3; ++i) {
    rot[size_t(i)].iteration = tra[size_t(i)].iteration = i;
    rot[size_t(i)].values = tra[size_t(i)].values = std::vector<float>(8, 0.0f);
    rot[size_t(i)].errors = std::vector<float>(8, 13.0f);  // less the prior pi: 9.86 at q = 0
    tra[size_t(i)].errors = std::vector<float>(8, 30.0f);  // less 1: 29
  }
  rot[0].axis = Vec3f::UnitY();
  rot[1].axis = Vec3f(0.1f, 1.0f, 0.0f).normalized();  // 5.7 degrees: agrees
  rot[2].axis = Vec3f::UnitX();                        // 90 degrees: does not
  const TypePrior pr{0.001, 3.14159265358979}, pt{0.001, 1.0};
  const JointDecision d = choose_type(rot[0], tra[0]);
  REQUIRE(d.type == MotionType::kRotation);
  const JointTrust t = joint_trust(rot, tra, d, false, pr, pt);
  CHECK(t.agreement == doctest::Approx(2.0 / 3));
  const double qr = 13.0 - 3.14159265358979, qt = 29.0;
  CHECK(t.margin == doctest::Approx(std::min(1.0, std::log(qt / qr) / std::log(2.0))));
  CHECK(t.fit == doctest::Approx(std::exp(-qr / 40.0)));  // the default fit scale
  ResolveConfig scale20;
  scale20.trust_fit_scale = 20;
  CHECK(joint_trust(rot, tra, d, false, pr, pt, scale20).fit == doctest::Approx(std::exp(-qr / 20.0)));
  CHECK(t.value == doctest::Approx(t.agreement * (0.5 + 0.5 * t.margin) * t.fit));
  CHECK(joint_trust(rot, tra, d, true, pr, pt).agreement == 1.0);  // the symmetry axis
  // An agreeing iteration whose valid targets sit at quarter turns does not count.
  const std::vector<float> turned = rot[1].values;
  rot[1].values = {1.5708f, -1.5708f, 0, 0, 0, 0, 0, 0};
  CHECK(joint_trust(rot, tra, d, false, pr, pt).agreement == doctest::Approx(1.0 / 3));
  ResolveConfig no_turns;
  no_turns.box_turn_tolerance = 0;
  CHECK(joint_trust(rot, tra, d, false, pr, pt, no_turns).agreement == doctest::Approx(2.0 / 3));
  rot[1].values = turned;
  // Types alike: no margin, lower trust.
  for (auto& a : tra) a.errors = std::vector<float>(8, 13.0f - 3.14159265f + 1.0f);
  const JointTrust u = joint_trust(rot, tra, d, false, pr, pt);
  CHECK(u.margin == doctest::Approx(0).epsilon(1e-6));
  CHECK(u.value < t.value);
}

TEST_CASE("choose_type by the best quarter of the errors, raw or less the small-motion priors") {
  // 8 members each. Best quarter (2): hinge {6, 6} at q = 0 pays the prior pi each; slider
  // {7, 7} at d = 0 pays 1 each.
  TypeAnnotation r, t;
  r.values = t.values = std::vector<float>(8, 0.0f);
  r.errors = {6, 6, 20, 30, 40, 50, 60, 70};
  t.errors = {7, 7, 9, 9, 9, 9, 9, 9};
  ResolveConfig cfg;
  cfg.type_choice = TypeChoice::kBestQuarter;
  const TypePrior pr{0.001, 3.14159265358979}, pt{0.001, 1.0};
  CHECK(best_quarter(r, {}) == doctest::Approx(6));
  CHECK(best_quarter(r, pr) == doctest::Approx(6 - 3.14159265358979));
  CHECK(choose_type(r, t, cfg, pr, pt).type == MotionType::kRotation);  // 6 against 7
  t.errors[0] = t.errors[1] = 5;
  CHECK(choose_type(r, t, cfg, pr, pt).type == MotionType::kTranslation);  // 6 against 5
  cfg.type_choice = TypeChoice::kBestQuarterAdjusted;
  CHECK(choose_type(r, t, cfg, pr, pt).type == MotionType::kRotation);  // 2.86 against 4
  t.errors[0] = t.errors[1] = 3;
  CHECK(choose_type(r, t, cfg, pr, pt).type == MotionType::kTranslation);  // 2.86 against 2
}

TEST_CASE("prefer_unblocked: the other type only when the chosen one is blocked by the margin more") {
  TypeAnnotation r, t;
  JointDecision d = choose_type(r, t);
  REQUIRE(d.type == MotionType::kRotation);
  CHECK_FALSE(prefer_unblocked(d, 0.9, 0.0, 0.0));  // margin 0: off
  CHECK_FALSE(prefer_unblocked(d, 0.3, 0.1, 0.25));
  CHECK(d.type == MotionType::kRotation);
  CHECK(prefer_unblocked(d, 0.6, 0.1, 0.25));
  CHECK(d.type == MotionType::kTranslation);
  CHECK(&d.chosen() == &t);
  CHECK_FALSE(prefer_unblocked(d, 0.6, 0.1, 0.25));  // the slider is the freer one: stays
}
