#include <doctest/doctest.h>

#include <cmath>
#include <numbers>

#include "pipeline/dataset_fixtures.h"
#include "ukmd/pipeline/load/pose.h"
#include "ukmd/pipeline/load/synthetic.h"

using namespace ukmd::pipeline;
using ukmd::Mesh;
using ukmd::Vec3d;
using ukmd::pipeline::testing::max_abs_diff;

TEST_CASE("rotation_about is right-handed Rodrigues about a normalised axis") {
  const auto R = rotation_about(Vec3d(0, 0, 2), std::numbers::pi / 2);
  CHECK((R * Vec3d::UnitX()).isApprox(Vec3d::UnitY(), 1e-12));
  ukmd::Points X(1, 3);
  X << 2, 0, 0;
  rotate_points(X, Vec3d::UnitY(), Vec3d(1, 0, 0), std::numbers::pi);
  CHECK(X(0, 0) == doctest::Approx(0.0).epsilon(1e-6));
  CHECK(std::abs(X(0, 2)) < 1e-6);
  CHECK_THROWS_AS(rotation_about(Vec3d::Zero(), 1.0), std::invalid_argument);
}

TEST_CASE("label_roots marks the parts touching the bottom band, with their footprints") {
  // A slab, a block on it, a block standing just above the floor, a thin panel standing on it.
  std::vector<Mesh> m = {box_mesh({0, 0, 0}, {1, 0.2f, 1}), box_mesh({0, 0.2f, 0}, {1, 1, 1}),
                         box_mesh({2, 0.01f, 0}, {3, 1, 1}), box_mesh({4, 0, 0}, {4.02f, 1, 0.5f})};
  const GroundContact g = label_roots({&m[0], &m[1], &m[2], &m[3]}, 1000, 0.05, ukmd::Rng(1));
  CHECK(g.root == std::vector<bool>{true, false, true, true});
  // The hull of samples spans the face (its corners are not sampled exactly): within 10 %.
  CHECK(g.footprint[0] == doctest::Approx(1.0).epsilon(0.1));
  CHECK(g.footprint[1] == 0.0);
  CHECK(g.footprint[2] == doctest::Approx(1.0).epsilon(0.1));
  CHECK(g.footprint[3] > 0.0);
  CHECK(g.footprint[3] <= 0.02 * 0.5 + 1e-6);  // the panel meets the floor along its edge
}

TEST_CASE("vary_pose moves a cut part with what it carries, and their GT with them") {
  // slab (root) - post (hinge about Y) - arm (hinge about X), the arm carried by the post.
  std::vector<Mesh> m = {box_mesh({-0.5f, 0, -0.5f}, {0.5f, 0.1f, 0.5f}),
                         box_mesh({-0.05f, 0.1f, -0.05f}, {0.05f, 0.9f, 0.05f}),
                         box_mesh({-0.05f, 0.9f, -0.04f}, {0.55f, 0.98f, 0.04f})};
  const std::vector<Mesh> rest = m;
  std::vector<GroundTruth> gt(3);
  gt[1].type = gt[2].type = MotionType::kRotation;
  gt[1].axis = Vec3d::UnitY();
  gt[1].min = -1.0;
  gt[1].max = 1.0;
  gt[2].axis = Vec3d::UnitX();
  gt[2].center = Vec3d(0, 0.94, 0);
  gt[2].min = -0.5;
  gt[2].max = 0.5;
  const auto gt0 = gt;
  PartGraph pre(3);
  pre.add_edge(0, 1);
  pre.add_edge(1, 2);
  const std::vector<bool> roots = {true, false, false};
  const auto carried = vary_pose(m, gt, roots, pre, 5, true, ukmd::Rng(11));
  CHECK(carried[1] == std::vector<int32_t>{2});
  CHECK(carried[2].empty());
  const double s1 = gt[1].pose_offset, s2 = gt[2].pose_offset;
  CHECK(s1 != 0.0);
  CHECK(s1 >= -1.0);
  CHECK(s1 <= 1.0);
  CHECK(gt[1].rebased_min() == doctest::Approx(-1.0 - s1));
  CHECK(gt[1].min == -1.0);  // parity: the range itself is not shifted (G4)
  // The arm's axis and pivot turned with the post.
  const auto R1 = rotation_about(Vec3d::UnitY(), s1);
  CHECK(gt[2].axis.isApprox(R1 * Vec3d::UnitX(), 1e-12));
  CHECK(gt[2].center.isApprox(R1 * gt0[2].center, 1e-12));
  // Geometry: post rotated by s1; arm rotated by s1 about the post axis, then by s2 about its
  // own (moved) axis.
  ukmd::Points post = rest[1].V, arm = rest[2].V;
  rotate_points(post, Vec3d::UnitY(), Vec3d::Zero(), s1);
  rotate_points(arm, Vec3d::UnitY(), Vec3d::Zero(), s1);
  rotate_points(arm, gt[2].axis, gt[2].center, s2);
  CHECK(max_abs_diff(m[1].V, post) < 1e-5f);
  CHECK(max_abs_diff(m[2].V, arm) < 1e-5f);
  CHECK(max_abs_diff(m[0].V, rest[0].V) == 0.0f);

  // Level 0 moves nothing; a slider-carried part keeps its own centre (G5).
  std::vector<Mesh> m0 = rest;
  auto g0 = gt0;
  vary_pose(m0, g0, roots, pre, 0, true, ukmd::Rng(11));
  CHECK(max_abs_diff(m0[2].V, rest[2].V) == 0.0f);
  CHECK(g0[1].pose_offset == 0.0);
  std::vector<Mesh> ms = rest;
  auto gs = gt0;
  gs[1].type = MotionType::kTranslation;
  gs[1].axis = Vec3d::UnitZ();
  vary_pose(ms, gs, roots, pre, 5, true, ukmd::Rng(2));
  CHECK(gs[2].center.isApprox(gt0[2].center + gs[1].pose_offset * Vec3d::UnitZ(), 1e-12));
  auto gp = gt0;
  gp[1] = gs[1];
  gp[1].pose_offset = 0;
  ms = rest;
  vary_pose(ms, gp, roots, pre, 5, false, ukmd::Rng(2));  // parity: the pivot's centre, moved
  CHECK(gp[2].center.isApprox(gp[1].center + gp[1].pose_offset * Vec3d::UnitZ(), 1e-12));
}

TEST_CASE("apply_up_rotation turns geometry and GT about +Y together") {
  std::vector<Mesh> m = {box_mesh({1, 0, 0}, {2, 1, 1})};
  std::vector<GroundTruth> gt(1);
  gt[0].type = MotionType::kRotation;
  gt[0].axis = Vec3d::UnitX();
  gt[0].center = Vec3d(1, 0, 0);
  const Mesh before = m[0];
  ukmd::Rng rng(5);
  const double phi = apply_up_rotation(m, gt, rng);
  const auto R = rotation_about(Vec3d::UnitY(), phi);
  CHECK(gt[0].axis.isApprox(R * Vec3d::UnitX(), 1e-12));
  CHECK(gt[0].center.isApprox(R * Vec3d(1, 0, 0), 1e-12));
  const Vec3d v0 = before.V.row(3).transpose().cast<double>();
  CHECK((m[0].V.row(3).transpose().cast<double>() - R * v0).norm() < 1e-5);
}
