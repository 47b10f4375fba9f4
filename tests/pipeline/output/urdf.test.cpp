#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "pipeline/sim_fixtures.h"
#include "ukmd/pipeline/load/mobility.h"
#include "ukmd/pipeline/output/sim.h"
#include "ukmd/pipeline/output/urdf.h"

namespace fs = std::filesystem;
using ukmd::Mesh;
using ukmd::Vec3d;
using namespace ukmd::pipeline;
using ukmd::pipeline::testing::box_mesh;

namespace {

// A cabinet: body (static), a door hinged at x = -0.5, z = 0.36 about +Y opening to -90 degrees,
// a drawer sliding along +Z by up to 0.4.
std::vector<KinPart> cabinet() {
  KinPart body{"body", box_mesh({-0.5, -0.5, -0.3}, {0.5, 0.5, 0.3}), {}};
  KinPart door{"door", box_mesh({-0.5, 0.0, 0.32}, {0.5, 0.5, 0.36}), {}};
  door.motion.type = MotionType::kRotation;
  door.motion.axis = Vec3d::UnitY();
  door.motion.center = Vec3d(-0.5, 0.0, 0.36);
  door.motion.min = -std::numbers::pi / 2;
  door.motion.max = 0.0;
  KinPart drawer{"drawer", box_mesh({-0.45, -0.45, -0.25}, {0.45, -0.05, 0.31}), {}};
  drawer.motion.type = MotionType::kTranslation;
  drawer.motion.axis = Vec3d::UnitZ();
  drawer.motion.center = Vec3d(0.0, -0.25, 0.0);
  drawer.motion.min = 0.0;
  drawer.motion.max = 0.4;
  return {body, door, drawer};
}

// Minimal XML scan: the element `<tag ...>` or `<tag .../>` starting at or after `from` whose
// name attribute (when `name` is given) matches; returns its text up to the matching close.
std::string element(const std::string& xml, const std::string& tag, const std::string& name = "") {
  size_t pos = 0;
  while ((pos = xml.find("<" + tag, pos)) != std::string::npos) {
    const size_t gt = xml.find('>', pos);
    const char next = xml[pos + 1 + tag.size()];
    if (next != ' ' && next != '>' && next != '/') {  // a longer tag name
      pos = gt;
      continue;
    }
    const std::string open = xml.substr(pos, gt - pos + 1);
    if (name.empty() || open.find("name=\"" + name + "\"") != std::string::npos) {
      if (open.ends_with("/>")) return open;
      const size_t close = xml.find("</" + tag + ">", gt);
      return xml.substr(pos, close + tag.size() + 3 - pos);
    }
    pos = gt;
  }
  return "";
}

std::string attr(const std::string& elem, const std::string& tag, const std::string& a) {
  const std::string e = element(elem, tag);
  const size_t p = e.find(" " + a + "=\"");
  if (p == std::string::npos) return "";
  const size_t b = p + a.size() + 3;
  return e.substr(b, e.find('"', b) - b);
}

Vec3d vec3(const std::string& s) {
  std::istringstream in(s);
  Vec3d v = Vec3d::Constant(NAN);
  in >> v.x() >> v.y() >> v.z();
  return v;
}

std::string slurp(const fs::path& p) { return read_text_file(p); }

bool have_check_urdf() { return std::system("command -v check_urdf >/dev/null 2>&1") == 0; }

// Runs check_urdf on `file`; true when it accepts it. Skips (true, with a message) without it.
bool check_urdf_accepts(const fs::path& file) {
  if (!have_check_urdf()) {
    MESSAGE("skipped: check_urdf not on PATH (Debian liburdfdom-tools)");
    return true;
  }
  const std::string cmd = "check_urdf '" + file.string() + "' >/dev/null 2>&1";
  return std::system(cmd.c_str()) == 0;
}

fs::path scratch_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("ukmd_urdf_test_" + name);
  fs::remove_all(d);
  return d;
}

}  // namespace

TEST_CASE("urdf: hinge and slider joints, frames at the pivots, meshes offset back") {
  const auto parts = cabinet();
  const Kinematics k = star_kinematics("cabinet 1", parts);
  REQUIRE(k.links.size() == 3);
  REQUIRE(k.joints.size() == 2);
  CHECK(k.name == "cabinet_1");
  CHECK(k.links[0].name == "base");
  CHECK(k.links[0].mesh.F.rows() == 12);

  const fs::path dir = scratch_dir("star");
  ModelFormats only_urdf;
  only_urdf.mjcf = false;
  const std::vector<fs::path> files = write_model(dir, k, only_urdf);
  REQUIRE(files.size() >= 7);  // urdf + 3 visual meshes + at least one collision piece each
  CHECK(files[0] == dir / "cabinet_1.urdf");
  for (const fs::path& f : files) CHECK(fs::exists(f));
  for (const auto& e : fs::directory_iterator(dir)) CHECK(e.path().extension() != ".tmp");
  const std::string xml = slurp(files[0]);
  CAPTURE(xml);

  const std::string door = element(xml, "joint", "joint_door_1");
  REQUIRE(!door.empty());
  CHECK(door.find("type=\"revolute\"") != std::string::npos);
  CHECK(attr(door, "parent", "link") == "base");
  CHECK(attr(door, "child", "link") == "door_1");
  CHECK((vec3(attr(door, "origin", "xyz")) - Vec3d(-0.5, 0.0, 0.36)).norm() < 1e-12);
  CHECK((vec3(attr(door, "axis", "xyz")) - Vec3d::UnitY()).norm() < 1e-12);
  CHECK(std::stod(attr(door, "limit", "lower")) == doctest::Approx(-std::numbers::pi / 2).epsilon(1e-12));
  CHECK(std::stod(attr(door, "limit", "upper")) == doctest::Approx(0.0));
  // The door link's mesh is offset by -pivot so it stays in place.
  const std::string door_link = element(xml, "link", "door_1");
  CHECK((vec3(attr(element(door_link, "visual"), "origin", "xyz")) - Vec3d(0.5, 0.0, -0.36)).norm() < 1e-12);
  CHECK((vec3(attr(element(door_link, "collision"), "origin", "xyz")) - Vec3d(0.5, 0.0, -0.36)).norm() < 1e-12);
  CHECK(attr(door_link, "mesh", "filename") == "cabinet_1_door_1.obj");
  CHECK(attr(element(door_link, "collision"), "mesh", "filename") == "cabinet_1_door_1_c0.obj");
  // The written meshes are the part's geometry, in the shape frame; the door's mass is its
  // box's (1 x 0.5 x 0.04 at density 1000, less the collision skin), centred on it.
  const Mesh door_obj = ukmd::read_obj(dir / "cabinet_1_door_1.obj");
  CHECK(door_obj.F.rows() == 12);
  CHECK((ukmd::bounding_box(door_obj).lo - ukmd::bounding_box(parts[1].mesh).lo).norm() == 0.0f);
  CHECK((ukmd::bounding_box(door_obj).hi - ukmd::bounding_box(parts[1].mesh).hi).norm() == 0.0f);
  const std::string inertial = element(door_link, "inertial");
  const double skin = 0.0025 * Vec3d(1.0, 1.0, 0.66).norm();  // of the cabinet's diagonal
  CHECK(std::stod(attr(inertial, "mass", "value")) ==
        doctest::Approx(1000 * (1.0 - 2 * skin) * (0.5 - 2 * skin) * (0.04 - 2 * skin)).epsilon(1e-4));
  CHECK((vec3(attr(inertial, "origin", "xyz")) - (Vec3d(0, 0.25, 0.34) - Vec3d(-0.5, 0.0, 0.36))).norm() < 1e-5);

  const std::string drawer = element(xml, "joint", "joint_drawer_2");
  CHECK(drawer.find("type=\"prismatic\"") != std::string::npos);
  CHECK((vec3(attr(drawer, "axis", "xyz")) - Vec3d::UnitZ()).norm() < 1e-12);
  CHECK((vec3(attr(drawer, "origin", "xyz")) - Vec3d(0.0, -0.25, 0.0)).norm() < 1e-12);
  CHECK(std::stod(attr(drawer, "limit", "lower")) == 0.0);
  CHECK(std::stod(attr(drawer, "limit", "upper")) == doctest::Approx(0.4));
  // The base sits at the shape origin.
  CHECK((vec3(attr(element(element(xml, "link", "base"), "visual"), "origin", "xyz"))).norm() == 0.0);

  CHECK(check_urdf_accepts(files[0]));
  fs::remove_all(dir);
}

TEST_CASE("urdf: nested joints compose frames, continuous hinges, check_urdf") {
  Kinematics k;
  k.name = "nested";
  k.links = {{"base", box_mesh({0, 0, 0}, {1, 1, 1})},
             {"lid", box_mesh({0, 1, 0}, {1, 1.1, 1})},
             {"knob", box_mesh({0.4, 1.1, 0.9}, {0.6, 1.2, 1.0})}};
  KinJoint lid{"lid_hinge", KinJointType::kRevolute, 0, 1, Vec3d::UnitX(), Vec3d(0, 1, 0), 0.0, 1.5};
  KinJoint knob{"knob_spin", KinJointType::kContinuous, 1, 2, Vec3d(0, 2, 0), Vec3d(0.5, 1.1, 0.95), 0, 0};
  k.joints = {lid, knob};
  const std::vector<LinkFiles> files = {{"b.obj", {}, {}}, {"l.obj", {}, {}}, {"k.obj", {}, {}}};
  const std::string xml = urdf_xml(k, files);
  CAPTURE(xml);
  const std::string kj = element(xml, "joint", "knob_spin");
  // Knob joint origin is relative to the lid frame (at the lid pivot).
  CHECK((vec3(attr(kj, "origin", "xyz")) - Vec3d(0.5, 0.1, 0.95)).norm() < 1e-12);
  CHECK((vec3(attr(kj, "axis", "xyz")) - Vec3d::UnitY()).norm() < 1e-12);  // normalised
  CHECK(kj.find("type=\"continuous\"") != std::string::npos);
  CHECK(kj.find("<limit") == std::string::npos);
  CHECK((vec3(attr(element(element(xml, "link", "knob"), "visual"), "origin", "xyz")) + Vec3d(0.5, 1.1, 0.95)).norm() <
        1e-12);

  const fs::path dir = scratch_dir("nested");
  const auto written = write_model(dir, k);
  CHECK(check_urdf_accepts(written[0]));
  fs::remove_all(dir);

  // Not a tree, bad names, unordered limits: refused before anything is written.
  Kinematics two_roots = k;
  two_roots.joints.pop_back();
  CHECK_THROWS_AS(check_kinematics(two_roots), std::invalid_argument);
  Kinematics cycle = k;
  cycle.joints.push_back({"back", KinJointType::kFixed, 2, 0, Vec3d::UnitY(), Vec3d::Zero(), 0, 0});
  CHECK_THROWS_AS(check_kinematics(cycle), std::invalid_argument);
  Kinematics badname = k;
  badname.links[1].name = "a<b";
  CHECK_THROWS_AS(check_kinematics(badname), std::invalid_argument);
  Kinematics badlim = k;
  badlim.joints[0].lower = 2.0;
  CHECK_THROWS_AS(write_model(scratch_dir("bad"), badlim), std::invalid_argument);
  CHECK(!fs::exists(fs::temp_directory_path() / "ukmd_urdf_test_bad" / "nested.urdf"));
}

TEST_CASE("mobility: writer output reads back through parse_mobility") {
  std::vector<MobilityEntry> in(5);
  in[0].id = 0;
  in[0].parent = -1;
  in[0].joint = "heavy";
  in[0].name = "body";
  in[0].node_ids = {3, 4};
  in[1].id = 1;
  in[1].parent = 0;
  in[1].name = "door";
  in[1].node_ids = {7};
  in[1].gt.type = MotionType::kRotation;
  in[1].gt.axis = Vec3d(0, 2, 0);
  in[1].gt.center = Vec3d(-0.3229034707136453, 0, 0.04352036807686092);
  in[1].gt.min = -std::numbers::pi / 2;
  in[1].gt.max = 0.25;
  in[2].id = 2;
  in[2].parent = 0;
  in[2].name = "drawer";
  in[2].node_ids = {9};
  in[2].gt.type = MotionType::kTranslation;
  in[2].gt.axis = Vec3d(0, 0, 1);
  in[2].gt.center = Vec3d(0.1, 0.2, 0.3);
  in[2].gt.min = 0.076;
  in[2].gt.max = 0.66;
  in[3].id = 3;
  in[3].parent = 0;
  in[3].name = "wheel";
  in[3].node_ids = {11};
  in[3].gt.type = MotionType::kRotation;
  in[3].gt.axis = Vec3d(1, 0, 0);
  in[3].gt.center = Vec3d(0, 0, 0);
  in[3].gt.no_limit = true;
  in[4].id = 4;
  in[4].parent = 0;
  in[4].joint = "something_new";  // unknown static kinds are written "static"
  in[4].name = "frame";
  in[4].node_ids = {12};

  const std::string text = mobility_json(in);
  CAPTURE(text);
  const std::vector<MobilityEntry> out = parse_mobility(text, "roundtrip.json");
  REQUIRE(out.size() == in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    CAPTURE(i);
    CHECK(out[i].id == in[i].id);
    CHECK(out[i].parent == in[i].parent);
    CHECK(out[i].name == in[i].name);
    CHECK(out[i].node_ids == in[i].node_ids);
    CHECK(out[i].gt.type == in[i].gt.type);
    if (!in[i].gt.movable()) continue;
    CHECK((out[i].gt.axis - in[i].gt.axis.normalized()).norm() < 1e-12);
    CHECK((out[i].gt.center - in[i].gt.center).norm() < 1e-12);
    CHECK(out[i].gt.no_limit == in[i].gt.no_limit);
    if (!in[i].gt.no_limit) {
      CHECK(out[i].gt.min == doctest::Approx(in[i].gt.min).epsilon(1e-12));
      CHECK(out[i].gt.max == doctest::Approx(in[i].gt.max).epsilon(1e-12));
    }
  }
  CHECK(out[0].joint == "heavy");
  CHECK(out[1].joint == "hinge");
  CHECK(out[2].joint == "slider");
  CHECK(out[4].joint == "static");
  CHECK(out[3].gt.min == doctest::Approx(-2 * std::numbers::pi));
  // Degrees in the file, like the dataset.
  CHECK(text.find("\"a\":-90.0") != std::string::npos);

  const fs::path path = fs::temp_directory_path() / "ukmd_urdf_test_mobility_v2.json";
  write_mobility(path, in);
  CHECK(read_text_file(path) == text);
  fs::remove(path);
}

TEST_CASE("urdf: real PartNet-Mobility shapes export and pass check_urdf") {
  const fs::path root = UKMD_TEST_DATA;
  const std::vector<fs::path> shapes = {root / "Door" / "8877", root / "Dishwasher" / "11826"};
  for (const fs::path& s : shapes) {
    if (!fs::exists(s / "mobility_v2.json")) {
      MESSAGE("skipped: PartNet-Mobility shape not found at " << s.string() << " (UKMD_TEST_DATA)");
      continue;
    }
    CAPTURE(s.string());
    const RawShape raw = read_raw_shape(s);
    const Kinematics k = kinematics_from_raw_shape(raw);
    CHECK(k.links.size() == raw.parts.size());
    CHECK(k.joints.size() + 1 == raw.parts.size());
    const fs::path dir = scratch_dir(raw.id);
    const auto written = write_model(dir, k);
    CHECK(check_urdf_accepts(written[0]));
    // The mobility writer reproduces the file's motions.
    std::vector<MobilityEntry> entries;
    for (const RawPart& p : raw.parts) entries.push_back(p.entry);
    const auto back = parse_mobility(mobility_json(entries), "re-export");
    REQUIRE(back.size() == entries.size());
    for (size_t i = 0; i < back.size(); ++i) {
      CHECK(back[i].gt.type == entries[i].gt.type);
      CHECK(back[i].gt.min == doctest::Approx(entries[i].gt.min));
      CHECK(back[i].gt.max == doctest::Approx(entries[i].gt.max));
      CHECK((back[i].gt.axis - entries[i].gt.axis).norm() < 1e-9);
    }
    fs::remove_all(dir);
  }
}
