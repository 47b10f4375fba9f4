// Dataset loading: a category folder of PartNet-Mobility objects -> Shapes and Joints, following
// METHOD.md §1 and §2 (per shape, in this order):
//   read files (mobility.h) -> range check (§1.3) -> roots (§1.4) -> pre graph + pose variation
//   (§1.5) [-> up rotation, G3] -> roots again -> part filters (§1.6) -> geometric graph (§1.7)
//   -> joints (§2).
// Every shape that fails a step is skipped with a Drop (drop_reason.h); the rest load. Shapes
// are processed in parallel (parallel_for over shapes), each from its own random stream
// Rng(seed).split(hash(shape id)), so results depend neither on the thread count nor on which
// other shapes are in the folder. Shapes come out in lexicographic id order (§1.9) and joints
// are concatenated in that order. Reads only: nothing in the input folder is written.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "ukmd/pipeline/load/drop_reason.h"
#include "ukmd/pipeline/load/joint.h"
#include "ukmd/pipeline/load/load_config.h"
#include "ukmd/pipeline/load/part.h"
#include "ukmd/pipeline/load/part_graph.h"

namespace ukmd::pipeline {

struct Shape {
  std::string id;                  // folder name
  std::filesystem::path dir;       // the object folder
  std::string category;            // meta.json model_cat
  int32_t num_mobility_parts = 0;  // entries in mobility_v2.json (before filtering)
  std::vector<Part> parts;         // kept parts, renumbered 0..n-1 (Part::id)
  PartGraph graph;                 // §1.7 graph over `parts`
  std::vector<int32_t> cut_parts;  // articulation points of `graph`, ascending
  double up_rotation = 0.0;        // G3 angle about +Y applied (0 when off)
  int32_t first_joint = 0;         // joints of this shape: Dataset::joints[first_joint + k]
  int32_t num_joints = 0;          // == parts.size()
};

struct LoadStats {
  int32_t folders = 0;   // object folders seen
  double seconds = 0.0;  // wall time of load_dataset
};

struct Dataset {
  std::filesystem::path root;  // the category folder
  std::string category;        // cfg.category, else the first loaded shape's model_cat
  std::vector<Shape> shapes;   // lexicographic id order
  std::vector<Joint> joints;   // all joints; Joint::index is the position here
  std::vector<Drop> drops;     // ordered by shape id, then part
  LoadStats stats;
};

// Per-shape processing of one object folder `dir` (exposed for tests and tools). On success
// returns true and fills `shape` and `joints` (Joint::index and shape_index left -1); part drops
// go to `drops`. On a shape-level skip returns false with the Drop appended; never throws for
// bad input.
bool load_shape(const std::filesystem::path& dir, const LoadConfig& cfg, Shape& shape, std::vector<Joint>& joints,
                std::vector<Drop>& drops);

// Loads every object folder (a subfolder holding mobility_v2.json) of `root`, or `root` itself
// if it is an object folder. Throws InputError when `root` is not a readable folder or when no
// shape loads (the message counts the drops by reason); std::invalid_argument for a bad cfg.
Dataset load_dataset(const std::filesystem::path& root, const LoadConfig& cfg);

// A folder of category folders (e.g. data/partnet-mobility): the subfolders of `root` that
// hold object folders, sorted; empty when `root` is itself an object or category folder.
std::vector<std::filesystem::path> category_folders(const std::filesystem::path& root);

// The stream seed of a shape id (FNV-1a 64 of the id): shape streams are Rng(seed).split(this).
uint64_t shape_stream(const std::string& id);

}  // namespace ukmd::pipeline
