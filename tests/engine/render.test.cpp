#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "ukmd/engine/box.h"
#include "ukmd/engine/bvh.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/render.h"

using ukmd::Image;
using ukmd::Mesh;
using ukmd::SceneMesh;
using ukmd::Vec3f;

namespace {

// An axis-aligned box [lo, hi] as a closed mesh.
Mesh box_mesh(const Vec3f& lo, const Vec3f& hi) { return ukmd::box_mesh(ukmd::aabb_as_box(lo, hi)); }

// A cabinet-like scene: a static body, a door in front hinged on its left edge (+Y axis).
struct Fixture {
  SceneMesh body{box_mesh({-0.5f, -0.5f, -0.3f}, {0.5f, 0.5f, 0.3f}), ukmd::kColorStatic};
  SceneMesh door{box_mesh({-0.5f, -0.5f, 0.32f}, {0.5f, 0.5f, 0.36f}), ukmd::kColorMoving};
  ukmd::Articulation hinge{ukmd::Articulation::Kind::kRotation, Vec3f::UnitY(), Vec3f(-0.5f, 0.0f, 0.36f), -1.2f, 0.0f};
};

bool is_orange(const uint8_t* p) { return p[0] > 120 && p[0] > p[1] + 40 && p[1] > p[2] + 30; }
bool is_blue(const uint8_t* p) { return p[2] > 100 && p[2] > p[0] + 40 && p[2] > p[1]; }
bool is_red(const uint8_t* p) { return p[0] > 100 && p[1] < p[0] / 3 && p[2] < p[0] / 3; }
bool is_white(const uint8_t* p) { return p[0] == 255 && p[1] == 255 && p[2] == 255; }

std::string rgb(const uint8_t* p) {
  return std::to_string(p[0]) + "," + std::to_string(p[1]) + "," + std::to_string(p[2]);
}

}  // namespace

TEST_CASE("render: colours land where the geometry projects") {
  ukmd::EmbreeDevice device;
  Fixture fx;
  const int W = 128, H = 128;
  const Vec3f axis_top(-0.5f, 0.62f, 0.36f);  // above the door: the axis arrow sticks out there
  std::vector<SceneMesh> scene = {
      fx.body,
      fx.door,
      {ukmd::cylinder_mesh(Vec3f(-0.5f, -0.7f, 0.36f), Vec3f(-0.5f, 0.7f, 0.36f), 0.03f), ukmd::kColorRotationAxis}};
  ukmd::RenderOptions opt;
  opt.width = W;
  opt.height = H;
  const ukmd::Camera cam = ukmd::fit_camera(
      ukmd::bounding_box(ukmd::merge_meshes(std::vector<Mesh>{scene[0].mesh, scene[1].mesh, scene[2].mesh})), W, H);
  const Image img = ukmd::render(device, scene, cam, opt);
  REQUIRE(img.width == W);
  REQUIRE(img.height == H);
  REQUIRE(img.rgb.size() == size_t(3 * W * H));

  // The door faces the camera (which looks from +Z): its centre is orange.
  const Eigen::Vector2f c = cam.project(Vec3f(0.0f, 0.0f, 0.36f), W, H);
  CAPTURE(c.transpose());
  CHECK(is_orange(img.at(int(c.x()), int(c.y()))));
  // The corners are background; the top of the axis, above the cabinet, is red.
  CHECK(is_white(img.at(0, 0)));
  CHECK(is_white(img.at(W - 1, H - 1)));
  const Eigen::Vector2f a = cam.project(axis_top, W, H);
  CAPTURE(rgb(img.at(int(a.x()), int(a.y()))));
  CHECK(is_red(img.at(int(a.x()), int(a.y()))));
  // Every scene corner projects inside the frame (the fitted camera sees it all).
  for (int k = 0; k < 8; ++k) {
    const Vec3f p((k & 1) ? 0.5f : -0.5f, (k & 2) ? 0.7f : -0.7f, (k & 4) ? 0.38f : -0.3f);
    const Eigen::Vector2f q = cam.project(p, W, H);
    CHECK(q.x() >= 0);
    CHECK(q.x() <= W);
    CHECK(q.y() >= 0);
    CHECK(q.y() <= H);
  }
}

TEST_CASE("render: the static body shows when the door is swung open") {
  ukmd::EmbreeDevice device;
  Fixture fx;
  ukmd::RenderOptions opt;
  opt.width = opt.height = 96;
  // Door open by 100 degrees (a negative angle about +Y swings +X towards +Z): the front of the body at its centre is now visible, and blue.
  const std::vector<SceneMesh> scene = {
      fx.body, {ukmd::articulate(fx.door.mesh, fx.hinge, -100.0f * std::numbers::pi_v<float> / 180.0f), fx.door.color}};
  const ukmd::Camera cam =
      ukmd::fit_camera({Vec3f(-1.5f, -0.6f, -0.4f), Vec3f(0.6f, 0.6f, 1.4f)}, 96, 96, Vec3f(0.0f, 0.0f, 1.0f));
  const Image img = ukmd::render(device, scene, cam, opt);
  const Eigen::Vector2f c = cam.project(Vec3f(0.2f, 0.0f, 0.3f), 96, 96);
  CAPTURE(rgb(img.at(int(c.x()), int(c.y()))));
  CHECK(is_blue(img.at(int(c.x()), int(c.y()))));
}

TEST_CASE("render: deterministic bytes for any thread count") {
  ukmd::EmbreeDevice device;
  Fixture fx;
  ukmd::RenderOptions opt;
  opt.width = 80;
  opt.height = 64;
  const std::vector<SceneMesh> scene = {fx.body, fx.door, ukmd::axis_arrow(fx.hinge, ukmd::bounding_box(fx.body.mesh))};
  const int threads = ukmd::num_threads();
  const std::vector<uint8_t> a = ukmd::encode_png(ukmd::render(device, scene, opt));
  const std::vector<uint8_t> b = ukmd::encode_png(ukmd::render(device, scene, opt));
  ukmd::set_num_threads(1);
  const std::vector<uint8_t> c = ukmd::encode_png(ukmd::render(device, scene, opt));
  ukmd::set_num_threads(threads);
  CHECK(a == b);
  CHECK(a == c);
  REQUIRE(a.size() > 8);
  CHECK(a[1] == 'P');
  CHECK(a[2] == 'N');
  CHECK(a[3] == 'G');
}

TEST_CASE("render: strip, contact sheet and PNG file") {
  ukmd::EmbreeDevice device;
  Fixture fx;
  ukmd::RenderOptions opt;
  opt.width = opt.height = 64;
  opt.samples_per_side = 1;
  const std::vector<SceneMesh> fixed = {fx.body}, moving = {fx.door};
  const Image strip = ukmd::render_strip(device, fixed, moving, fx.hinge, 4, opt);
  CHECK(strip.width == 4 * 64);
  CHECK(strip.height == 64);
  // Frame 0 (closed) and frame 3 (open) differ; a translation strip works too.
  std::vector<uint8_t> f0, f3;
  for (int y = 0; y < 64; ++y) {
    f0.insert(f0.end(), strip.at(0, y), strip.at(0, y) + 3 * 64);
    f3.insert(f3.end(), strip.at(192, y), strip.at(192, y) + 3 * 64);
  }
  CHECK(f0 != f3);
  const ukmd::Articulation slide{ukmd::Articulation::Kind::kTranslation, Vec3f::UnitZ(), Vec3f::Zero(), 0.0f, 0.4f};
  CHECK(ukmd::render_strip(device, fixed, moving, slide, 2, opt).width == 128);

  const std::vector<Image> imgs = {strip, ukmd::Image(40, 30, ukmd::kColorMoving), ukmd::Image(20, 20)};
  const std::vector<std::string> labels = {"hinge 0", "slider", "#2"};
  const Image sheet = ukmd::contact_sheet(imgs, 2, labels, 4, 1);
  CHECK(sheet.width == 4 + 2 * (256 + 4));
  CHECK(sheet.height == 4 + 2 * (64 + 10 + 4));
  // Cell 1 (top right) starts with the orange image; the label row under cell 0 has dark text.
  CHECK(is_orange(sheet.at(4 + 260 + 1, 5)));
  bool dark = false;
  for (int y = 4 + 64; y < 4 + 64 + 10; ++y)
    for (int x = 4; x < 4 + 60; ++x) dark = dark || sheet.at(x, y)[0] < 50;
  CHECK(dark);
  CHECK_THROWS_AS(ukmd::contact_sheet(imgs, 2, std::vector<std::string>{"one"}), std::invalid_argument);

  const std::filesystem::path path = std::filesystem::temp_directory_path() / "ukmd_render_test_sheet.png";
  ukmd::write_png(path, sheet);
  std::ifstream in(path, std::ios::binary);
  const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  CHECK(bytes == ukmd::encode_png(sheet));
  std::filesystem::remove(path);
}

TEST_CASE("render: meshes and arguments") {
  const Mesh cyl = ukmd::cylinder_mesh(Vec3f::Zero(), Vec3f(0, 0, 2), 0.5f, 8);
  CHECK(cyl.F.rows() == 32);
  const ukmd::Aabb b = ukmd::bounding_box(cyl);
  CHECK(b.lo.z() == doctest::Approx(0));
  CHECK(b.hi.z() == doctest::Approx(2));
  CHECK(b.hi.x() == doctest::Approx(0.5));
  // Outward winding: the closed cylinder has a positive signed volume, close to pi r^2 h.
  double vol = 0;
  for (int f = 0; f < cyl.F.rows(); ++f) {
    const Vec3f p = cyl.V.row(cyl.F(f, 0)), q = cyl.V.row(cyl.F(f, 1)), r = cyl.V.row(cyl.F(f, 2));
    vol += p.dot(q.cross(r)) / 6.0;
  }
  CHECK(vol > 0.8 * std::numbers::pi * 0.25 * 2);
  CHECK(vol < std::numbers::pi * 0.25 * 2);
  const Mesh arrow = ukmd::arrow_mesh(Vec3f::Zero(), Vec3f(1, 0, 0), 0.01f, 6);
  CHECK(ukmd::bounding_box(arrow).hi.x() == doctest::Approx(1));

  const ukmd::Articulation quarter{ukmd::Articulation::Kind::kRotation, Vec3f::UnitY(), Vec3f(1, 0, 0), 0, 0};
  Mesh pt;
  pt.V = ukmd::Points(1, 3);
  pt.V << 2, 0, 0;
  const Mesh turned = ukmd::articulate(pt, quarter, std::numbers::pi_v<float> / 2);
  // Right-handed about +Y through (1,0,0): (2,0,0) -> (1,0,-1).
  CHECK(turned.V(0, 0) == doctest::Approx(1).epsilon(1e-5));
  CHECK(turned.V(0, 2) == doctest::Approx(-1).epsilon(1e-5));

  ukmd::EmbreeDevice device;
  ukmd::RenderOptions bad;
  bad.width = 0;
  CHECK_THROWS_AS(ukmd::render(device, std::vector<SceneMesh>{}, bad), std::invalid_argument);
  ukmd::RenderOptions small;
  small.width = small.height = 8;
  const Image empty = ukmd::render(device, std::vector<SceneMesh>{}, small);
  CHECK(is_white(empty.at(4, 4)));
}
