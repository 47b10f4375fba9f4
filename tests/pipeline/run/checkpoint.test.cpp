// Checkpoints: each reader gives back what its writer wrote, and refuses, naming the file,
// text that does not fit the run.
#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

#include "ukmd/engine/check.h"
#include "ukmd/pipeline/run/checkpoint.h"

using namespace ukmd;
using namespace ukmd::pipeline;

namespace {

void refused(auto&& read, const std::string& text, const char* what) {
  CAPTURE(text);
  std::string message;
  try {
    read(text);
  } catch (const InputError& e) {
    message = e.what();
  }
  CHECK(message.find("ck/x.json") != std::string::npos);
  CHECK(message.find(what) != std::string::npos);
}

StageCheckpoint stage_of_3() {
  StageCheckpoint s;
  for (int32_t j = 0; j < 3; ++j) {
    TypeAnnotation a;
    a.iteration = 1;
    a.group_loss = 0.1 * j + 1.0 / 3.0;
    a.axis = Vec3f(0.6f, 0.8f, 0.0f), a.pivot = Vec3f(0.1f, float(j), -0.3f);
    a.group = {j, (j + 1) % 3};
    a.values = {0.5f, -0.25f}, a.errors = {1.5f, 20.0f};
    if (j != 1) a.local = {0.01f, 0.375f};  // joint 1 as written before |l_t| was recorded
    if (j != 1) a.reconstruction = {1.25f, 18.5f};
    s.joints.push_back(a);
  }
  s.alpha = 0.75;
  s.encoder_loss = 8.065496;
  return s;
}

}  // namespace

TEST_CASE("checkpoint: a stage reads back bit for bit, its ranges derived again") {
  const StageCheckpoint a = stage_of_3();
  const StageCheckpoint b = parse_stage_checkpoint(stage_checkpoint_json(a), MotionType::kRotation, {}, 3, "x.json");
  CHECK(stage_checkpoint_json(b) == stage_checkpoint_json(a));
  REQUIRE(b.joints.size() == 3);
  CHECK(b.joints[2].pivot == a.joints[2].pivot);
  CHECK(b.joints[0].group_loss == a.joints[0].group_loss);
  CHECK(b.joints[0].local == a.joints[0].local);
  CHECK(b.joints[1].local.empty());
  CHECK(b.joints[2].reconstruction == a.joints[2].reconstruction);
  CHECK(b.joints[1].reconstruction.empty());
  CHECK(*b.alpha == 0.75);
  const MotionRange r = motion_range(MotionType::kRotation, a.joints[1].values, a.joints[1].errors);
  CHECK(b.joints[1].range.lo == r.lo);
  CHECK(b.joints[1].range.confidence == r.confidence);
}

TEST_CASE("checkpoint: a stage that does not fit the run is refused") {
  const auto read = [](const std::string& t) {
    return parse_stage_checkpoint(t, MotionType::kTranslation, {}, 3, "ck/x.json");
  };
  const nlohmann::json good = nlohmann::json::parse(stage_checkpoint_json(stage_of_3()));
  refused(read, R"({"joints": []})", "has 0 joints, the run 3");
  refused(read, "{", "malformed");
  nlohmann::json j = good;
  j["joints"][1]["group"][1] = 3;
  refused(read, j.dump(), "does not fit");
  j = good;
  j["joints"][1]["values"] = nlohmann::json::array();
  j["joints"][1]["errors"] = nlohmann::json::array();
  refused(read, j.dump(), "does not fit");
  j = good;
  j["joints"][0]["errors"].push_back(1.0);
  refused(read, j.dump(), "does not fit");
  j = good;
  j["joints"][2]["local"].push_back(1.0);
  refused(read, j.dump(), "does not fit");
  j = good;
  j["joints"][0]["reconstruction"].push_back(1.0);
  refused(read, j.dump(), "does not fit");
  j = good;
  j["joints"][0]["axis"] = {1, 0};
  refused(read, j.dump(), "malformed");
  // A number beyond float's range would read as infinity and write back as null.
  for (const char* field : {"values", "errors", "local", "reconstruction", "axis", "pivot"}) {
    j = good;
    j["joints"][2][field][0] = 1e39;
    refused(read, j.dump(), "beyond float's range");
  }
  CHECK_NOTHROW(read(good.dump()));
}

TEST_CASE("checkpoint: grouping and run configuration read back, misfits refused") {
  Grouping g;
  g.n = 2, g.distance = {0, 0.5, 0.25, 0}, g.clusters = {{1}, {0}}, g.epochs = 12;
  const Grouping h = parse_grouping_checkpoint(grouping_checkpoint_json(g), 2, "x.json");
  CHECK(h.distance == g.distance);
  CHECK(h.clusters == g.clusters);
  CHECK(h.epochs == 12);
  const auto read = [](const std::string& t) { return parse_grouping_checkpoint(t, 2, "ck/x.json"); };
  refused([](const std::string& t) { return parse_grouping_checkpoint(t, 3, "ck/x.json"); },
          grouping_checkpoint_json(g), "has 2 joints, the run 3");
  g.clusters = {{1}, {2}};
  refused(read, grouping_checkpoint_json(g), "outside 0..1");
  g.clusters = {{1}, {0}}, g.distance.pop_back();
  refused(read, grouping_checkpoint_json(g), "n x n");

  RunCheckpoint r{"/data/Laptop", RunConfig::make("fast")};
  r.config.seed = 7;
  const RunCheckpoint s = parse_run_checkpoint(run_checkpoint_json(r), "x.json");
  CHECK(s.input == r.input);
  CHECK(run_checkpoint_json(s) == run_checkpoint_json(r));
  const auto read_run = [](const std::string& t) { return parse_run_checkpoint(t, "ck/x.json"); };
  nlohmann::json j = nlohmann::json::parse(run_checkpoint_json(r));
  j["config"]["profile"] = "slow";
  refused(read_run, j.dump(), "unusable configuration");
  // A checkpoint from before motion.slider_ybox_axes was computed without it.
  CHECK(s.config.motion_slider_ybox_axes);
  j = nlohmann::json::parse(run_checkpoint_json(r));
  j["config"]["motion"].erase("slider_ybox_axes");
  j["config"]["resolve"].erase("contact_pivot_spread");
  j["config"]["resolve"].erase("support_footprint");
  j["config"]["resolve"].erase("nfold_symmetric_axis");
  j["config"]["resolve"].erase("contact_axis_elongation");
  j["config"]["resolve"].erase("force_static_needs_root");
  j["config"]["resolve"].erase("frame_axis_degrees");
  j["config"]["resolve"].erase("slider_upright_degrees");
  j["config"]["resolve"].erase("flat_slider_ratio");
  j["config"]["resolve"].erase("symmetric_slider_turns");
  j["config"]["resolve"].erase("type_local_weight");
  j["config"]["resolve"].erase("range_clearance");
  j["config"]["resolve"].erase("two_part_root_static");
  const RunConfig old = read_run(j.dump()).config;
  CHECK_FALSE(old.motion_slider_ybox_axes);
  CHECK(old.resolve.contact_pivot_spread == 0);
  CHECK(old.resolve.support_footprint == 0);
  CHECK_FALSE(old.resolve.nfold_symmetric_axis);
  CHECK(old.resolve.contact_axis_elongation == 0);
  CHECK_FALSE(old.resolve.force_static_needs_root);
  CHECK(old.resolve.frame_axis_degrees == 0);
  CHECK(old.resolve.slider_upright_degrees == 0);
  CHECK(old.resolve.flat_slider_ratio == 0);
  CHECK_FALSE(old.resolve.symmetric_slider_turns);
  CHECK(old.resolve.type_local_weight < 0);
  CHECK(old.resolve.range_clearance == 0);
  CHECK_FALSE(old.resolve.two_part_root_static);
  CHECK(old.resolve.range.extension == r.config.resolve.range.extension);  // present: as stored
  j = nlohmann::json::parse(run_checkpoint_json(r));
  j["config"]["no_such_key"] = 1;
  refused(read_run, j.dump(), "no_such_key");
  j.erase("input");
  refused(read_run, j.dump(), "malformed");
}
