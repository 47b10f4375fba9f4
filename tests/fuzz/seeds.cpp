// Writes the fuzz targets' synthetic seeds through the writers the readers pair with, so the
// seeds are always in the current format: checkpoints (config, grouping, stages with and
// without encoder state), shape results, and a model state of the state target's model.
//   fuzz_seeds <corpus root>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "fuzz.h"
#include "ukmd/engine/file.h"
#include "ukmd/pipeline/run/checkpoint.h"
#include "ukmd/pipeline/output/shape_result.h"

using namespace ukmd;
using namespace ukmd::pipeline;
namespace fs = std::filesystem;

namespace {

StageCheckpoint stage(int32_t n, bool encoder) {
  StageCheckpoint s;
  for (int32_t j = 0; j < n; ++j) {
    TypeAnnotation a;
    a.iteration = encoder ? 1 : 0;
    a.group_loss = 0.01 * (j + 1);
    a.axis = Vec3f(0, 1, 0), a.pivot = Vec3f(0.1f * float(j), 0, -0.2f);
    a.group = {j, (j + 1) % n, (j + 2) % n};
    a.values = {0.5f, -0.25f, 1.0f}, a.errors = {1.5f, 20.0f, 3.0f};
    s.joints.push_back(a);
  }
  if (encoder) s.alpha = 0.75, s.encoder_loss = 8.06;
  return s;
}

ShapeResult shape(bool slider) {
  ShapeResult s{"910001", "StorageFurniture", 0.5, {}};
  PartResult base;
  base.mobility_index = 0, base.filtered_index = 0, base.name = "frame", base.root = true;
  PartResult door = base;
  door.mobility_index = 1, door.filtered_index = 1, door.name = slider ? "drawer" : "door", door.root = false;
  door.type = door.motion = slider ? MotionType::kTranslation : MotionType::kRotation;
  door.axis = {0, 1, 0}, door.origin = {0.4, 0, 0.3}, door.origin_used = !slider;
  door.lo = 0, door.hi = 1.5, door.moving_group = {1}, door.base = {0};
  door.confidence = {30, 12, 0.7, 2, 1};
  door.trust = {0.6, 1, 0.4, 0.8};
  door.chosen_rotation = 1, door.chosen_translation = 0, door.group = {1, 3, 5};
  door.n_valid = 10, door.n_bins = 8, door.sigma = 0.2, door.part_diag = 1.1;
  door.gt = {door.type, {0, 1, 0}, {0.4, 0, 0.3}, 0, 1.57, -0.1, 1.47};
  if (slider) door.blocked = {0.5, 0.0};
  s.parts = {base, door};
  return s;
}

void put(const fs::path& f, const std::string& text) {
  fs::create_directories(f.parent_path());
  write_file_durable(f, text);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_seeds <corpus root>\n");
    return 2;
  }
  const fs::path root = argv[1];
  put(root / "checkpoint" / "config.json", run_checkpoint_json({"/data/Laptop", RunConfig::make("fast")}));
  Grouping g;
  g.n = 3, g.distance = {0, 1, 2, 1, 0, 3, 2, 3, 0}, g.clusters = {{1, 2}, {0, 2}, {0, 1}}, g.epochs = 9;
  put(root / "checkpoint" / "grouping.json", grouping_checkpoint_json(g));
  put(root / "checkpoint" / "it0.json", stage_checkpoint_json(stage(3, false)));
  put(root / "checkpoint" / "it1.json", stage_checkpoint_json(stage(4, true)));
  put(root / "shape_result" / "hinge.json", shape_result_json(shape(false)));
  put(root / "shape_result" / "slider.json", shape_result_json(shape(true)));
  fuzz::StateModel model;  // the state target's model
  const std::vector<nn::StateEntry<float>> entries = model.entries();
  fs::create_directories(root / "state");
  nn::save_state(root / "state" / "model.state", std::span<const nn::StateEntry<float>>(entries));
  return 0;
}
