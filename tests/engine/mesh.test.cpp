#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "ukmd/engine/check.h"
#include "ukmd/engine/mesh.h"

using ukmd::Mesh;

namespace {

// Message of the InputError thrown by parse_obj(text, "t.obj"); empty when none is thrown.
std::string obj_error(const std::string& text) {
  try {
    (void)ukmd::parse_obj(text, "t.obj");
  } catch (const ukmd::InputError& e) {
    return e.what();
  }
  return "";
}

Mesh unit_cube() {  // quads, so the parser's fan triangulation is exercised
  return ukmd::parse_obj(
      "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
      "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n");
}

}  // namespace

TEST_CASE("parse_obj reads every face-corner form, polygons, relative indices, ignores the rest") {
  const std::string text =
      "# a comment\r\n"
      "mtllib thing.mtl\n"
      "o instance_0/name#with-hash\n"
      "g group\n"
      "usemtl red\n"
      "s off\n"
      "v 0 0 0\r\n"
      "v 1 0 0 1.0\n"          // optional w
      "v 1 1 0 0.5 0.5 0.5\n"  // vertex colour
      "v +0 1e0 -0.0  # trailing comment\n"
      "vt 0 0\nvt 1 0\nvn 0 0 1\n"
      "f 1 2 3\n"
      "f 1/1 3/2 4/1\n"
      "f 1//1 2//1 3//1\n"
      "f 1/1/1 3/2/1 4/2/1\n"
      "f -4 -3 -2 -1\n"  // a quad of relative indices: two triangles
      "l 1 2\n";
  const Mesh m = ukmd::parse_obj(text);
  REQUIRE(m.V.rows() == 4);
  REQUIRE(m.F.rows() == 6);
  CHECK(m.V(3, 1) == 1.0f);
  CHECK(m.F.row(0) == Eigen::RowVector3i(0, 1, 2));
  CHECK(m.F.row(1) == Eigen::RowVector3i(0, 2, 3));
  CHECK(m.F.row(4) == Eigen::RowVector3i(0, 1, 2));  // fan around the first corner
  CHECK(m.F.row(5) == Eigen::RowVector3i(0, 2, 3));
  CHECK(ukmd::surface_area(m) == doctest::Approx(3.0));
}

TEST_CASE("parse_obj accepts forward references and an empty file") {
  const Mesh m = ukmd::parse_obj("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
  CHECK(m.F.rows() == 1);
  const Mesh e = ukmd::parse_obj("");
  CHECK(e.V.rows() == 0);
  CHECK(e.F.rows() == 0);
}

TEST_CASE("bad OBJ input throws InputError naming the file and line") {
  const std::string v3 = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  CHECK(obj_error(v3 + "f 1 2 4\n").find("t.obj:4:") == 0);        // out of range
  CHECK(obj_error("f 1 2 9\n" + v3).find("t.obj:1:") == 0);        // forward, never defined
  CHECK(obj_error(v3 + "f 0 1 2\n").find("t.obj:4:") == 0);        // index 0
  CHECK(obj_error(v3 + "f -1 -2 -4\n").find("t.obj:4:") == 0);     // relative too far back
  CHECK(obj_error(v3 + "f 1 2\n").find("t.obj:4:") == 0);          // < 3 corners
  CHECK(obj_error(v3 + "f 1 2 x\n").find("t.obj:4:") == 0);        // malformed index
  CHECK(obj_error(v3 + "f 1/a 2 3\n").find("t.obj:4:") == 0);      // malformed vt
  CHECK(obj_error("v 0 0 0\nv 1 nan 0\n").find("t.obj:2:") == 0);  // NaN
  CHECK(obj_error("v 0 0 0\nv 1 inf 0\n").find("non-finite") != std::string::npos);
  CHECK(obj_error("v 0 0 1e999\n").find("t.obj:1:") == 0);  // overflows float
  CHECK(obj_error("v 0 0 1.0abc\n").find("malformed number") != std::string::npos);
  CHECK(obj_error("v 0 0\n").find("t.obj:1:") == 0);  // too few coordinates
  CHECK(obj_error(v3 + "f 1 2 3\n") == "");
  try {
    (void)ukmd::read_obj("/nonexistent/dir/missing.obj");
    FAIL("no exception");
  } catch (const ukmd::InputError& e) {
    CHECK(std::string(e.what()).find("missing.obj") != std::string::npos);
  }
}

TEST_CASE("surface area, degenerate triangles, bounding box") {
  Mesh cube = unit_cube();
  CHECK(cube.F.rows() == 12);
  CHECK(ukmd::surface_area(cube) == doctest::Approx(6.0).epsilon(1e-12));
  // A zero-area triangle is kept but adds nothing.
  const Mesh degen = ukmd::parse_obj("v 0 0 0\nv 1 1 1\nv 2 2 2\nf 1 2 3\nf 1 1 2\n");
  CHECK(degen.F.rows() == 2);
  CHECK(ukmd::surface_area(degen) == 0.0);
  const ukmd::Aabb box = ukmd::bounding_box(cube);
  CHECK(box.lo == ukmd::Vec3f::Zero());
  CHECK(box.hi == ukmd::Vec3f::Ones());
  const ukmd::Aabb empty = ukmd::bounding_box(ukmd::Points(0, 3));
  CHECK(empty.lo.x() > empty.hi.x());
  Mesh bad = cube;
  bad.F(3, 1) = 8;
  CHECK_THROWS_AS(ukmd::surface_area(bad), std::invalid_argument);
}

TEST_CASE("merge_meshes stacks vertices and offsets faces") {
  Mesh a = unit_cube();
  Mesh b = unit_cube();
  b.V.col(0).array() += 5.0f;
  const std::vector<Mesh> both{a, b};
  const Mesh m = ukmd::merge_meshes(both);
  CHECK(m.V.rows() == 16);
  CHECK(m.F.rows() == 24);
  CHECK(m.F.bottomRows(12) == (b.F.array() + 8).matrix());
  CHECK(ukmd::surface_area(m) == doctest::Approx(12.0));
  const Mesh* ptrs[] = {&b, &a};
  const Mesh m2 = ukmd::merge_meshes(std::span<const Mesh* const>(ptrs));
  CHECK(m2.V.row(0) == b.V.row(0));
  CHECK(ukmd::merge_meshes(std::span<const Mesh>()).V.rows() == 0);
}

TEST_CASE("write_obj then read_obj round-trips exactly") {
  Mesh m = unit_cube();
  m.V *= 0.1234567f;  // values without short decimal forms
  m.V(2, 1) = -3.0e-7f;
  const std::filesystem::path dir = std::filesystem::path(UKMD_BINARY_DIR) / "test-tmp";
  std::filesystem::create_directories(dir);
  const std::filesystem::path p = dir / "mesh_roundtrip.obj";
  ukmd::write_obj(p, m);
  const Mesh r = ukmd::read_obj(p);
  CHECK(r.V == m.V);
  CHECK(r.F == m.F);
  std::filesystem::remove(p);
  CHECK_THROWS_AS(ukmd::write_obj("/nonexistent/dir/x.obj", m), std::runtime_error);
}

TEST_CASE("read_obj on real PartNet-Mobility parts (skipped when the data is absent)") {
  const std::filesystem::path dir = std::filesystem::path(UKMD_TEST_DATA) / "Box" / "100664" / "textured_objs";
  if (!std::filesystem::exists(dir)) return;
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".obj") continue;
    CAPTURE(entry.path().string());
    const Mesh m = ukmd::read_obj(entry.path());
    CHECK(m.F.rows() > 0);
    CHECK(ukmd::surface_area(m) > 0);
    ++files;
  }
  CHECK(files > 0);
}
