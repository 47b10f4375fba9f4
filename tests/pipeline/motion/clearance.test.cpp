// Motion clearance: a drawer in an open-front carcass can slide out along its runners and
// nowhere else; synthetic cabinets' drawers have their runner axis as the freest box axis.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "pipeline/dataset_fixtures.h"
#include "ukmd/engine/box.h"
#include "ukmd/engine/sampling.h"
#include "ukmd/pipeline/motion/clearance.h"
#include "ukmd/pipeline/output/evaluate.h"
#include "ukmd/pipeline/motion/motion_init.h"
#include "ukmd/pipeline/load/synthetic.h"

using namespace ukmd;
using namespace ukmd::pipeline;
using ukmd::pipeline::testing::TempDir;

namespace {
// Carcass: inner space x in [-0.45, 0.45], y in [-0.25, 0.25], z in [-0.5, 0.5], open at +z.
Mesh carcass() {
  const float t = 0.02f;
  const Mesh walls[] = {box_mesh({-0.45f - t, -0.25f - t, -0.5f - t}, {0.45f + t, -0.25f, 0.5f}),  // bottom
                        box_mesh({-0.45f - t, 0.25f, -0.5f - t}, {0.45f + t, 0.25f + t, 0.5f}),    // top
                        box_mesh({-0.45f - t, -0.25f, -0.5f - t}, {-0.45f, 0.25f, 0.5f}),          // left
                        box_mesh({0.45f, -0.25f, -0.5f - t}, {0.45f + t, 0.25f, 0.5f}),            // right
                        box_mesh({-0.45f, -0.25f, -0.5f - t}, {0.45f, 0.25f, -0.5f})};             // back
  return merge_meshes(walls);
}
// A drawer inside the carcass: its surface samples and their box.
Joint drawer(uint64_t seed) {
  Rng rng(seed);
  Joint j;
  j.mov_pc = sample_surface(box_mesh({-0.4f, -0.2f, -0.45f}, {0.4f, 0.2f, 0.48f}), 600, rng);
  j.mov_box = min_volume_box(j.mov_pc);
  return j;
}
}  // namespace

TEST_CASE("clearance: a drawer slides out of an open-front carcass, not sideways, up or back") {
  EmbreeDevice dev;
  const TriangleBvh bvh(dev, carcass());
  const Joint j = drawer(3);
  const float d = 0.5f;
  CHECK(blocked_fraction(bvh, j.mov_pc, {0, 0, 1}, d) == 0.0);
  CHECK(blocked_fraction(bvh, j.mov_pc, {0, 0, -1}, d) > 0.3);
  CHECK(blocked_fraction(bvh, j.mov_pc, {1, 0, 0}, d) > 0.3);
  CHECK(blocked_fraction(bvh, j.mov_pc, {0, -1, 0}, d) > 0.3);
  CHECK(blocked_fraction(bvh, j.mov_pc, {1, 0, 0}, 0.0f) == 0.0);  // no sweep, nothing met
  const auto axes = axes_by_extent(j.mov_box);
  const std::vector<float> b = slider_axis_blocking(bvh, j, axes);
  REQUIRE(b.size() == 3);
  for (size_t k = 0; k < 3; ++k) {
    CAPTURE(k);
    if (std::abs(axes[k].z()) > 0.99f) CHECK(b[k] == 0.0f);
    else CHECK(b[k] > 0.3f);
  }
}

// At rest (pose level 0: drawers shut, doors closed). Posed, a drawer pulled far out or a
// neighbour's open door leaves room in other directions too; the gate is relative for that
// (measured on the real StorageFurniture drawers: bench/RESULTS.md "Held slider axes").
TEST_CASE("clearance: the drawers of synthetic cabinets at rest are free only along their runners") {
  TempDir tmp;
  write_synthetic_collection(SynthCategory::kCabinet, 6, 2, tmp.path);
  LoadConfig lc;
  lc.part_points = 512;
  lc.pose_level = 0;
  const Dataset data = load_dataset(tmp.path / "StorageFurniture", lc);
  std::vector<MotionJoint> mj;
  for (const Joint& j : data.joints) mj.push_back(motion_joint_from(j));
  MotionConfig held;
  held.slider_ybox_axes = false;
  measure_clearance(data, mj, held);
  std::vector<MotionJoint> my = mj;
  held.slider_ybox_axes = true;
  measure_clearance(data, my, held);  // one share per held direction; these boxes coincide
  for (size_t i = 0; i < mj.size(); ++i) {
    REQUIRE(my[i].axis_blocked.size() == slider_held_axes(my[i], true).size());
    for (size_t k = 0; k < 3; ++k) CHECK(my[i].axis_blocked[k] == mj[i].axis_blocked[k]);
  }
  MotionConfig mc = MotionConfig::make(MotionType::kTranslation, MotionProfile::Fast);
  mc.slider_box_axes = mc.slider_clearance = true;
  int drawers = 0;
  for (size_t i = 0; i < mj.size(); ++i) {
    const Joint& j = data.joints[i];
    REQUIRE(mj[i].axis_blocked.size() == 3);
    if (j.gt.type != MotionType::kTranslation) continue;
    ++drawers;
    const auto inits = motion_inits(mj[i], mc);
    bool runner = false;
    for (const MotionInit& m : inits) runner |= axis_error_deg(m.axis.cast<double>(), j.gt.axis) < 1.0;
    CAPTURE(j.shape_id);
    CAPTURE(mj[i].axis_blocked[0]);
    CAPTURE(mj[i].axis_blocked[1]);
    CAPTURE(mj[i].axis_blocked[2]);
    CHECK(runner);
    CHECK(inits.size() < 3);
    const auto axes = axes_by_extent(j.mov_box);
    size_t freest = 0;
    for (size_t k = 1; k < 3; ++k)
      if (mj[i].axis_blocked[k] < mj[i].axis_blocked[freest]) freest = k;
    CHECK(axis_error_deg(axes[freest].cast<double>(), j.gt.axis) < 1.0);
  }
  CHECK(drawers >= 2);
}

TEST_CASE("clearance: swept motions, a drawer turned through its carcass is blocked, slid out it is not") {
  EmbreeDevice dev;
  const TriangleBvh bvh(dev, carcass());
  const Joint j = drawer(5);
  const Vec3f up(0, 1, 0), front(0, 0, 1), hinge_at_front(-0.4f, 0, 0.48f);
  // Slides: out of the open front free, into the back wall blocked; q = 0 moves nothing.
  CHECK(motion_blocked_fraction(bvh, j.mov_pc, MotionType::kTranslation, front, {}, 0.5, 1) == 0.0);
  CHECK(motion_blocked_fraction(bvh, j.mov_pc, MotionType::kTranslation, front, {}, -0.5, 1) > 0.3);
  CHECK(motion_blocked_fraction(bvh, j.mov_pc, MotionType::kTranslation, front, {}, 0.0, 1) == 0.0);
  // Turned like a door about its front-left edge: the back of the drawer swings into the left wall.
  const double b_turn = motion_blocked_fraction(bvh, j.mov_pc, MotionType::kRotation, up, hinge_at_front, -1.2, 8);
  CHECK(b_turn > 0.3);
  // A scalar twin: the same arcs cut into 64 chords block about as many samples.
  CHECK(std::abs(motion_blocked_fraction(bvh, j.mov_pc, MotionType::kRotation, up, hinge_at_front, -1.2, 64) - b_turn) <
        0.1);
  // Over a range: the freer of the two ends; an end too short to move anything is ignored.
  CHECK(range_blocked_fraction(bvh, j, MotionType::kTranslation, front, {}, -0.5, 0.5) == 0.0);
  CHECK(range_blocked_fraction(bvh, j, MotionType::kTranslation, front, {}, -0.5, 0.001) > 0.3);
  CHECK(range_blocked_fraction(bvh, j, MotionType::kTranslation, front, {}, -0.001, 0.001) == 0.0);
  CHECK(range_blocked_fraction(bvh, j, MotionType::kRotation, up, hinge_at_front, -1.2, 0.0) > 0.3);
}

namespace {
// A closed box (top face at y = 0) and its lid, a plate on top hinged about +x at the back
// edge (y = 0, z = -0.4), posed open by `open` radians (the front lifts).
Mesh closed_box() { return box_mesh({-0.5f, -0.3f, -0.4f}, {0.5f, 0.0f, 0.4f}); }
const Vec3f kLidPivot(0, 0, -0.4f);
Joint lid(double open, uint64_t seed) {
  Rng rng(seed);
  Joint j;
  const Points flat = sample_surface(box_mesh({-0.5f, 0.0f, -0.4f}, {0.5f, 0.02f, 0.4f}), 600, rng);
  const Eigen::Matrix3f R = Eigen::AngleAxisf(float(-open), Vec3f::UnitX()).toRotationMatrix();
  j.mov_pc = flat;
  for (Eigen::Index i = 0; i < flat.rows(); ++i)
    j.mov_pc.row(i) = (R * (flat.row(i).transpose() - kLidPivot) + kLidPivot).transpose();
  j.mov_box = min_volume_box(j.mov_pc);
  return j;
}
}  // namespace

TEST_CASE("clearance: a range's ends cut back to where the part meets the rest of its shape") {
  EmbreeDevice dev;
  const Vec3f x(1, 0, 0), front(0, 0, 1);
  {
    // A lid open by 0.8 rad closes by +0.8 onto its box, and beyond that passes through it;
    // opening further (negative) is free.
    const TriangleBvh bvh(dev, closed_box());
    const Joint j = lid(0.8, 7);
    CHECK(free_range_end(bvh, j, MotionType::kRotation, x, kLidPivot, 2.0, 0.2) == doctest::Approx(0.8).epsilon(0.05));
    CHECK(free_range_end(bvh, j, MotionType::kRotation, x, kLidPivot, 0.5, 0.2) == 0.5);  // short of the box: kept
    CHECK(free_range_end(bvh, j, MotionType::kRotation, x, kLidPivot, -1.0, 0.2) == -1.0);
    CHECK(free_range_end(bvh, j, MotionType::kRotation, x, kLidPivot, 0.0, 0.2) == 0.0);
    // Shut (resting on its box: its lower face touches the top at once), it still opens.
    const Joint shut = lid(0.0, 8);
    CHECK(free_range_end(bvh, shut, MotionType::kRotation, x, kLidPivot, -1.5, 0.2) == -1.5);
    CHECK(std::abs(free_range_end(bvh, shut, MotionType::kRotation, x, kLidPivot, 1.0, 0.2)) < 0.05);
    // An end shorter than the probe (the farthest sample moved by 1 % of the diagonal) says
    // nothing about a stop and stays.
    CHECK(free_range_end(bvh, shut, MotionType::kRotation, x, kLidPivot, 0.001, 0.2) == 0.001);
    // A tolerance of the whole part keeps every end.
    CHECK(free_range_end(bvh, j, MotionType::kRotation, x, kLidPivot, 2.0, 0.999) > 1.9);
  }
  {
    // The drawer (back face at z = -0.45) slides out freely; back, it meets the back wall at
    // z = -0.5 after 0.05, and the share blocked grows as its sides follow.
    const TriangleBvh bvh(dev, carcass());
    const Joint j = drawer(9);
    CHECK(free_range_end(bvh, j, MotionType::kTranslation, front, {}, 0.5, 0.2) == 0.5);
    const double back = free_range_end(bvh, j, MotionType::kTranslation, front, {}, -0.5, 0.2);
    CHECK(back < -0.04);
    CHECK(back > -0.5);
    // A stricter tolerance stops sooner.
    CHECK(free_range_end(bvh, j, MotionType::kTranslation, front, {}, -0.5, 0.05) > back);
  }
}
