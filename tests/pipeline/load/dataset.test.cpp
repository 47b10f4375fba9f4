#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "pipeline/dataset_fixtures.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/pipeline/load/dataset.h"
#include "ukmd/pipeline/load/pose.h"
#include "ukmd/pipeline/load/synthetic.h"

using namespace ukmd::pipeline;
using namespace ukmd::pipeline::testing;
using ukmd::Vec3d;

namespace {

LoadConfig level(int L, uint64_t seed = 0) {
  LoadConfig c;
  c.pose_level = L;
  c.seed = seed;
  return c;
}

ukmd::Mesh parse_obj_text(const char* text) { return ukmd::parse_obj(text); }

const Drop* find_drop(const Dataset& ds, const std::string& id) {
  for (const Drop& d : ds.drops)
    if (d.shape_id == id && d.part < 0) return &d;
  return nullptr;
}

}  // namespace

TEST_CASE("gen -> load round trip: every category reads back with exact ground truth") {
  TempDir tmp;
  for (SynthCategory c : kAllSynthCategories) {
    CAPTURE(to_string(c));
    const auto shapes = write_synthetic_collection(c, 4, 17, tmp.path);
    const fs::path dir = tmp.path / std::string(model_cat(c));
    const Dataset ds = load_dataset(dir, level(0));
    CHECK(ds.category == model_cat(c));
    REQUIRE(ds.shapes.size() == shapes.size());  // the generator's shapes survive every filter
    CHECK(ds.drops.empty());
    for (size_t s = 0; s < shapes.size(); ++s) {
      const Shape& sh = ds.shapes[s];
      CHECK(sh.id == shapes[s].id);
      REQUIRE(sh.parts.size() == shapes[s].entries.size());
      for (const Part& p : sh.parts) {
        const SynthEntry& e = shapes[s].entries[p.mobility_index];
        const GroundTruth want = expected_ground_truth(e);
        CHECK(p.name == e.name);
        CHECK(p.joint == e.joint);
        CHECK(p.gt.type == want.type);
        CHECK(p.gt.min == want.min);  // exact: JSON doubles round-trip
        CHECK(p.gt.max == want.max);
        CHECK(p.gt.axis == want.axis);
        CHECK(p.gt.center == want.center);
        CHECK(p.gt.no_limit == e.no_limit);
        CHECK(p.gt.pose_offset == 0.0);
        CHECK(p.objs.size() == e.pieces.size());
      }
      CHECK(sh.num_joints == static_cast<int32_t>(sh.parts.size()));
      // The body (entry 0) is the ground part and the base of every moving part.
      CHECK(sh.parts[0].is_root);
      for (int32_t k = 0; k < sh.num_joints; ++k) {
        const Joint& j = ds.joints[sh.first_joint + k];
        CHECK(j.shape_index == static_cast<int32_t>(s));
        CHECK(j.index == sh.first_joint + k);
        CHECK(j.part_id == k);
        CHECK(j.mov_part_indices.front() == k);
        if (k > 0) CHECK(j.base_part_indices == std::vector<int32_t>{0});
        CHECK(j.mov_pc.rows() == 1024);
        CHECK(j.base_pc.rows() == 1024);
        CHECK(j.mov_pc.allFinite());
        CHECK(j.base_pc.allFinite());
      }
    }
  }
}

TEST_CASE("synthetic collections vary in size, part count and joint type, and are reproducible") {
  std::map<size_t, int> part_counts;
  int hinges = 0, sliders = 0;
  float w_lo = 1e9f, w_hi = 0;
  for (int i = 0; i < 20; ++i) {
    ukmd::Rng r = ukmd::Rng(5).split(i);
    const SynthShape s = make_synthetic_shape(SynthCategory::kCabinet, "1", r);
    ++part_counts[s.entries.size()];
    for (const auto& e : s.entries) {
      hinges += e.joint == "hinge";
      sliders += e.joint == "slider";
    }
    const auto bb = ukmd::bounding_box(s.entries[0].pieces[0].second);
    w_lo = std::min(w_lo, bb.hi.x() - bb.lo.x());
    w_hi = std::max(w_hi, bb.hi.x() - bb.lo.x());
  }
  CHECK(part_counts.size() >= 3);
  CHECK(hinges > 0);
  CHECK(sliders > 0);
  CHECK(w_hi - w_lo > 0.3f);
  TempDir a, b;
  write_synthetic_collection(SynthCategory::kBox, 3, 8, a.path);
  write_synthetic_collection(SynthCategory::kBox, 3, 8, b.path);
  const auto sa = snapshot(a.path), sb = snapshot(b.path);
  REQUIRE(sa.size() == sb.size());
  for (auto ia = sa.begin(), ib = sb.begin(); ia != sa.end(); ++ia, ++ib) CHECK(ia->second.first == ib->second.first);
  CHECK(box_mesh({0, 0, 0}, {1, 2, 3}).F.rows() == 12);
  CHECK(ukmd::surface_area(box_mesh({0, 0, 0}, {1, 2, 3})) == doctest::Approx(22.0));
  CHECK_THROWS_AS(synth_category_from_string("sofa"), std::invalid_argument);
  CHECK(synth_category_from_string("StorageFurniture") == SynthCategory::kCabinet);
}

TEST_CASE("pose variation keeps ground truth consistent with the moved geometry") {
  TempDir tmp;
  write_synthetic_shape(crane_shape("500001"), tmp.path / "500001");
  write_synthetic_collection(SynthCategory::kLaptop, 2, 3, tmp.path);
  for (uint64_t seed : {1u, 2u, 3u}) {
    CAPTURE(seed);
    const Dataset rest = load_dataset(tmp.path / "500001", level(0, seed));
    const Dataset posed = load_dataset(tmp.path / "500001", level(5, seed));
    REQUIRE(rest.shapes.size() == 1);
    REQUIRE(posed.shapes.size() == 1);
    const auto& P0 = rest.shapes[0].parts;
    const auto& P5 = posed.shapes[0].parts;
    REQUIRE(P5.size() == 3);
    CHECK(P5[0].is_root);
    CHECK_FALSE(P5[1].is_root);
    CHECK(P5[1].carried == std::vector<int32_t>{2});
    const double s1 = P5[1].gt.pose_offset, s2 = P5[2].gt.pose_offset;
    CHECK(std::abs(s1) > 0.0);
    CHECK(s1 >= P5[1].gt.min);
    CHECK(s1 <= P5[1].gt.max);
    CHECK(P5[1].gt.rebased_max() == doctest::Approx(P5[1].gt.max - s1));
    // The arm's axis and pivot moved with the post.
    const auto R1 = rotation_about(P0[1].gt.axis, s1);
    CHECK(P5[2].gt.axis.isApprox(R1 * P0[2].gt.axis, 1e-12));
    CHECK(P5[2].gt.center.isApprox(R1 * (P0[2].gt.center - P0[1].gt.center) + P0[1].gt.center, 1e-12));
    // And so did the geometry: post by s1; arm by s1 about the post, then by s2 about its own axis.
    ukmd::Points post = P0[1].mesh.V, arm = P0[2].mesh.V;
    rotate_points(post, P0[1].gt.axis, P0[1].gt.center, s1);
    rotate_points(arm, P0[1].gt.axis, P0[1].gt.center, s1);
    rotate_points(arm, P5[2].gt.axis, P5[2].gt.center, s2);
    CHECK(max_abs_diff(P5[1].mesh.V, post) < 1e-5f);
    CHECK(max_abs_diff(P5[2].mesh.V, arm) < 1e-5f);
    CHECK(P5[0].mesh.V == P0[0].mesh.V);
    // Joints: slab {0} on post; post {1, 2} on slab; arm {2} on post.
    const auto& J = posed.joints;
    REQUIRE(J.size() == 3);
    CHECK(J[1].mov_part_indices == std::vector<int32_t>{1, 2});
    CHECK(J[1].base_part_indices == std::vector<int32_t>{0});
    CHECK(J[2].base_part_indices == std::vector<int32_t>{1});
    CHECK(J[2].gt.axis == P5[2].gt.axis);
  }
  // Laptops: the lid is moved about its own (unchanged) hinge line by its offset.
  const Dataset l0 = load_dataset(tmp.path / "Laptop", level(0, 4));
  const Dataset l5 = load_dataset(tmp.path / "Laptop", level(5, 4));
  for (size_t s = 0; s < l5.shapes.size(); ++s) {
    const Part& a = l0.shapes[s].parts[1];
    const Part& b = l5.shapes[s].parts[1];
    CHECK(b.gt.axis == a.gt.axis);
    ukmd::Points V = a.mesh.V;
    rotate_points(V, a.gt.axis, a.gt.center, b.gt.pose_offset);
    CHECK(max_abs_diff(b.mesh.V, V) < 1e-5f);
  }
}

TEST_CASE("random up rotation turns the shape and its ground truth together (G3)") {
  TempDir tmp;
  write_synthetic_shape(crane_shape("500002"), tmp.path / "500002");
  LoadConfig c0 = level(0, 6), c1 = level(0, 6);
  c1.random_up_rotation = true;
  const Dataset a = load_dataset(tmp.path, c0), b = load_dataset(tmp.path, c1);
  const double phi = b.shapes.at(0).up_rotation;
  CHECK(phi != 0.0);
  const auto R = rotation_about(Vec3d::UnitY(), phi);
  const Part& pa = a.shapes[0].parts[2];
  const Part& pb = b.shapes[0].parts[2];
  CHECK(pb.gt.axis.isApprox(R * pa.gt.axis, 1e-12));
  CHECK(pb.gt.center.isApprox(R * pa.gt.center, 1e-12));
  ukmd::Points V = pa.mesh.V;
  rotate_points(V, Vec3d::UnitY(), Vec3d::Zero(), phi);
  CHECK(max_abs_diff(pb.mesh.V, V) < 1e-5f);
}

TEST_CASE("bad input: each broken shape is skipped with the right reason, the rest loads, nothing is written") {
  TempDir tmp;
  const auto good = write_synthetic_collection(SynthCategory::kBox, 2, 1, tmp.path);
  const fs::path dir = tmp.path / "Box";
  auto clone = [&](const std::string& id) {
    fs::copy(dir / good[0].id, dir / id, fs::copy_options::recursive);
    return dir / id;
  };
  write_text(clone("800001") / "mobility_v2.json", "[{\"id\": 0, \"joint\": ");  // corrupt JSON
  fs::remove(clone("800002") / "textured_objs" / "new-0.obj");                   // missing OBJ
  write_text(clone("800003") / "textured_objs" / "new-0.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
  {
    const fs::path p = clone("800004") / "mobility_v2.json";
    std::string t = read_text_file(p);
    t.replace(t.find("\"hinge\""), 7, "\"spiral\"");  // unknown joint
    write_text(p, t);
  }
  fs::remove(clone("800005") / "meta.json");  // missing meta
  {
    SynthShape flat = crane_shape("800006");  // a part whose only mesh has zero area
    flat.entries[2].pieces[0].second = parse_obj_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n");
    write_synthetic_shape(flat, dir / "800006");
  }
  fs::create_directories(dir / "800008");                           // empty folder
  write_text(clone("800009") / "textured_objs" / "new-0.obj", "");  // empty OBJ
  write_text(clone("800010") / "textured_objs" / "new-0.obj", std::string("\x7f\x01\xfe binary \x02\n\x03", 13));
  const auto before = snapshot(tmp.path);
  const Dataset ds = load_dataset(dir, LoadConfig{});
  CHECK(snapshot(tmp.path) == before);
  CHECK(ds.shapes.size() == 2);
  const std::map<std::string, DropReason> want = {
      {"800001", DropReason::kMalformedFile}, {"800002", DropReason::kMissingFile},
      {"800003", DropReason::kBadMesh},       {"800004", DropReason::kUnknownJointType},
      {"800005", DropReason::kMissingFile},   {"800006", DropReason::kBadMesh},
      {"800008", DropReason::kMissingFile},   {"800009", DropReason::kBadMesh},
      {"800010", DropReason::kBadMesh}};
  for (const auto& kv : want) {
    const std::string& id = kv.first;  // not a structured binding: clang 14 cannot capture one
    CAPTURE(id);
    const Drop* d = find_drop(ds, id);
    REQUIRE(d != nullptr);
    CHECK(d->reason == kv.second);
  }
  CHECK(find_drop(ds, "800001")->detail.find("mobility_v2.json") != std::string::npos);
  CHECK(find_drop(ds, "800002")->detail.find("new-0.obj") != std::string::npos);
  CHECK(find_drop(ds, "800003")->detail.find("new-0.obj") != std::string::npos);
  CHECK(find_drop(ds, "800004")->detail.find("spiral") != std::string::npos);
  CHECK(find_drop(ds, "800005")->detail.find("meta.json") != std::string::npos);
  CHECK(find_drop(ds, "800009")->detail.find("new-0.obj") != std::string::npos);
  CHECK(find_drop(ds, "800010")->detail.find("new-0.obj") != std::string::npos);

  // Category filter, and a folder with nothing loadable.
  LoadConfig cat;
  cat.category = "Laptop";
  const Dataset none = [&] {
    try {
      return load_dataset(dir, cat);
    } catch (const ukmd::InputError& e) {
      CHECK(std::string(e.what()).find("category_mismatch") != std::string::npos);
      return Dataset{};
    }
  }();
  CHECK(none.shapes.empty());
  TempDir bad;
  fs::copy(dir / "800001", bad.path / "800001", fs::copy_options::recursive);
  CHECK_THROWS_AS(load_dataset(bad.path, LoadConfig{}), ukmd::InputError);
  CHECK_THROWS_AS(load_dataset(bad.path / "nope", LoadConfig{}), ukmd::InputError);
  LoadConfig wrong;
  wrong.pose_level = 7;
  CHECK_THROWS_AS(load_dataset(dir, wrong), std::invalid_argument);
}

TEST_CASE("range_excludes_rest and the part filters drop with their reasons") {
  TempDir tmp;
  SynthShape s = crane_shape("500003");
  s.entries[2].limit_a = 10;  // arm range [10, 30] degrees: excludes the rest pose
  write_synthetic_shape(s, tmp.path / "500003");
  SynthShape t = crane_shape("500004");
  SynthEntry speck;  // a tiny part and a two-piece part, both on the slab
  speck.name = "speck";
  speck.joint = "static";
  speck.pieces.emplace_back("speck", box_mesh({0.3f, 0.1f, 0.3f}, {0.33f, 0.13f, 0.33f}));
  SynthEntry pair;
  pair.name = "pair";
  pair.joint = "static";
  pair.pieces.emplace_back("a", box_mesh({-0.5f, 0.1f, 0.3f}, {-0.2f, 0.4f, 0.45f}));
  pair.pieces.emplace_back("b", box_mesh({0.2f, 0.1f, 0.3f}, {0.5f, 0.4f, 0.45f}));
  t.entries.push_back(speck);
  t.entries.push_back(pair);
  write_synthetic_shape(t, tmp.path / "500004");
  const Dataset ds = load_dataset(tmp.path, level(5, 2));
  REQUIRE(find_drop(ds, "500003") != nullptr);
  CHECK(find_drop(ds, "500003")->reason == DropReason::kRangeExcludesRest);
  REQUIRE(ds.shapes.size() == 1);
  CHECK(ds.shapes[0].parts.size() == 3);
  CHECK(ds.shapes[0].num_mobility_parts == 5);
  std::map<int32_t, DropReason> part_drops;
  for (const Drop& d : ds.drops)
    if (d.part >= 0) part_drops[d.part] = d.reason;
  CHECK(part_drops.at(3) == DropReason::kPartTooSmall);
  CHECK(part_drops.at(4) == DropReason::kPartMultiComponent);
}

TEST_CASE("loading is deterministic and independent of the thread count") {
  TempDir tmp;
  write_synthetic_collection(SynthCategory::kCabinet, 4, 2, tmp.path);
  const fs::path dir = tmp.path / "StorageFurniture";
  const int saved = ukmd::num_threads();
  ukmd::set_num_threads(1);
  const Dataset a = load_dataset(dir, level(5, 3));
  ukmd::set_num_threads(2);
  const Dataset b = load_dataset(dir, level(5, 3));
  ukmd::set_num_threads(saved);
  const Dataset c = load_dataset(dir, level(5, 4));
  REQUIRE(a.joints.size() == b.joints.size());
  bool differs = false;
  for (size_t k = 0; k < a.joints.size(); ++k) {
    CHECK(a.joints[k].mov_pc == b.joints[k].mov_pc);
    CHECK(a.joints[k].base_pc == b.joints[k].base_pc);
    CHECK(a.joints[k].contact_mov == b.joints[k].contact_mov);
    CHECK(a.joints[k].gt.pose_offset == b.joints[k].gt.pose_offset);
    if (k < c.joints.size()) differs = differs || !(a.joints[k].mov_pc == c.joints[k].mov_pc);
  }
  CHECK(differs);  // another seed, other samples
  // A shape's stream depends on its id only, not on its neighbours in the folder.
  Shape one;
  std::vector<Joint> joints;
  std::vector<Drop> drops;
  REQUIRE(load_shape(dir / a.shapes[1].id, level(5, 3), one, joints, drops));
  CHECK(joints.at(0).mov_pc == a.joints[a.shapes[1].first_joint].mov_pc);
}

TEST_CASE("real data: one small category loads end to end") {
  const fs::path root = UKMD_TEST_DATA;
  const fs::path dir = root / "Door";
  if (!fs::is_directory(dir)) {
    MESSAGE("skipped: PartNet-Mobility data not found at " << dir.string() << " (UKMD_TEST_DATA)");
    return;
  }
  const auto before = snapshot(dir);
  LoadConfig cfg;
  cfg.category = "Door";
  const Dataset ds = load_dataset(dir, cfg);
  CHECK(snapshot(dir) == before);
  CHECK(ds.category == "Door");
  REQUIRE(!ds.shapes.empty());
  int movable = 0;
  for (const Joint& j : ds.joints) {
    CHECK(j.mov_pc.rows() == 1024);
    CHECK(j.base_pc.rows() == 1024);
    CHECK(j.mov_pc.allFinite());
    CHECK(j.base_pc.allFinite());
    CHECK(j.mov_box.z.minCoeff() >= 1e-6f);
    CHECK(j.contact_mov.size() == 102);
    if (j.gt.movable()) {
      ++movable;
      CHECK(j.gt.axis.norm() == doctest::Approx(1.0));
      CHECK(range_contains_rest(j.gt.min, j.gt.max));
    }
  }
  CHECK(movable > 0);
  for (const Shape& s : ds.shapes) {
    CHECK(s.parts.size() >= 2);
    CHECK(std::any_of(s.parts.begin(), s.parts.end(), [](const Part& p) { return p.is_root; }));
  }
  MESSAGE("Door: " << ds.shapes.size() << " shapes, " << ds.joints.size() << " joints, " << ds.drops.size()
                   << " drops, " << ds.stats.seconds << " s");
}
