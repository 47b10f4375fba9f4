#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>

#include <Eigen/LU>

#include "ukmd/pipeline/load/joint.h"
#include "ukmd/pipeline/load/synthetic.h"

using namespace ukmd::pipeline;
using ukmd::Points;

TEST_CASE("contact_indices: smallest step multiple with >= K pairs, first K in moving-major order") {
  ukmd::Rng rng(4);
  Points M(40, 3), B(30, 3);
  for (int i = 0; i < 40; ++i) M.row(i) << float(rng.uniform()), float(rng.uniform()), 0.0f;
  for (int i = 0; i < 30; ++i) B.row(i) << float(rng.uniform()), float(rng.uniform()), 0.05f;
  std::vector<int32_t> mi, bi;
  const int K = 25;
  const double tau = contact_indices(M, B, K, 0.002, mi, bi);
  REQUIRE(mi.size() == size_t(K));
  // Brute force.
  auto count_below = [&](double t) {
    int c = 0;
    for (int m = 0; m < 40; ++m)
      for (int b = 0; b < 30; ++b) c += (M.row(m) - B.row(b)).cast<double>().norm() < t;
    return c;
  };
  CHECK(count_below(tau) >= K);
  CHECK(count_below(tau - 0.002) < K);
  std::vector<std::pair<int, int>> expect;
  for (int m = 0; m < 40 && int(expect.size()) < K; ++m)
    for (int b = 0; b < 30 && int(expect.size()) < K; ++b)
      if ((M.row(m) - B.row(b)).cast<double>().norm() < tau) expect.emplace_back(m, b);
  for (int k = 0; k < K; ++k) {
    CHECK(mi[k] == expect[k].first);
    CHECK(bi[k] == expect[k].second);
  }
}

TEST_CASE("build_joints on a crane: moving groups, bases and boxes are the known ones") {
  // slab 0 (root) - post 1 - arm 2; the post carries the arm.
  std::vector<Part> parts(3);
  parts[0].mesh = box_mesh({-0.5f, 0, -0.5f}, {0.5f, 0.1f, 0.5f});
  parts[1].mesh = box_mesh({-0.05f, 0.1f, -0.05f}, {0.05f, 0.9f, 0.05f});
  parts[2].mesh = box_mesh({-0.05f, 0.9f, -0.04f}, {0.55f, 0.98f, 0.04f});
  for (int i = 0; i < 3; ++i) {
    parts[i].id = i;
    parts[i].area = ukmd::surface_area(parts[i].mesh);
  }
  parts[0].is_root = true;
  parts[2].gt.type = MotionType::kRotation;
  PartGraph g(3);
  g.add_edge(0, 1);
  g.add_edge(1, 2);
  LoadConfig cfg;
  const auto joints = build_joints(parts, g, cfg, ukmd::Rng(9));
  REQUIRE(joints.size() == 3);
  CHECK(joints[0].mov_part_indices == std::vector<int32_t>{0});
  CHECK(joints[0].base_part_indices == std::vector<int32_t>{1});
  CHECK(joints[1].mov_part_indices == std::vector<int32_t>{1, 2});
  CHECK(joints[1].base_part_indices == std::vector<int32_t>{0});
  CHECK(joints[2].mov_part_indices == std::vector<int32_t>{2});
  CHECK(joints[2].base_part_indices == std::vector<int32_t>{1});
  CHECK(joints[1].base_pool_parts == std::vector<int32_t>{0, 2});  // slab area > arm area
  CHECK(joints[2].gt.type == MotionType::kRotation);
  for (const Joint& j : joints) {
    CHECK(j.mov_pc.rows() == 1024);
    CHECK(j.base_pc.rows() == 1024);
    CHECK(j.mov_comp_count == 1);
    CHECK(j.contact_mov.size() == 102);
    CHECK(j.contact_base.size() == 102);
    CHECK(j.contact_threshold > 0.0);
  }
  // Arm joint: moving OBB ~ the arm (0.6 x 0.08 x 0.08, ascending), base box ~ the post.
  const auto& arm = joints[2];
  std::vector<float> z = {arm.mov_box.z[0], arm.mov_box.z[1], arm.mov_box.z[2]};
  CHECK(z[0] <= z[1]);
  CHECK(z[1] <= z[2]);
  CHECK(z[2] == doctest::Approx(0.30).epsilon(0.03));
  CHECK(z[0] == doctest::Approx(0.04).epsilon(0.1));
  CHECK(arm.mov_box.R.determinant() == doctest::Approx(1.0).epsilon(1e-4));
  CHECK(arm.base_box.z[1] == doctest::Approx(0.40).epsilon(0.03));  // y half-height of the post
  CHECK(arm.base_box.c.y() == doctest::Approx(0.5).epsilon(0.02));
  CHECK(std::abs(arm.base_box.R(1, 1)) == doctest::Approx(1.0));  // Y-aligned
  // The post's base is the slab, clipped to the slab's box: all of B lies in the slab.
  for (int i = 0; i < joints[1].base_pc.rows(); ++i) CHECK(joints[1].base_pc(i, 1) <= 0.1f + 1e-3f);
}

TEST_CASE("build_joints drops the shape when the base part moves with p") {
  // 0 - 1 - 2 with no root: the component of 2 is root-free, so it joins 1's moving group, and
  // 2 (the larger neighbour) would be its base.
  std::vector<Part> parts(3);
  parts[0].mesh = box_mesh({0, 0, 0}, {0.3f, 0.3f, 0.3f});
  parts[1].mesh = box_mesh({0.3f, 0, 0}, {0.6f, 0.3f, 0.3f});
  parts[2].mesh = box_mesh({0.6f, 0, 0}, {1.6f, 1.0f, 1.0f});
  for (int i = 0; i < 3; ++i) parts[i].area = ukmd::surface_area(parts[i].mesh);
  PartGraph g(3);
  g.add_edge(0, 1);
  g.add_edge(1, 2);
  try {
    build_joints(parts, g, LoadConfig{}, ukmd::Rng(1));
    FAIL("expected a ShapeSkipped");
  } catch (const ShapeSkipped& e) {
    CHECK(e.reason == DropReason::kBaseInMovingGroup);
  }
}
