// LoadConfig: every knob of dataset loading and joint construction (METHOD.md §1, §2) in one
// typed table, built by a tool and passed by const& (libraries never read argv or env).
// Defaults reproduce the released code ("parity"); the improvement flags of METHOD.md §10
// (G3, G5, G24) are named after their gap and default to the code's behaviour unless noted.
// All lengths are in the dataset's own units (no normalisation anywhere, §0).
#pragma once

#include <cstdint>
#include <string>

namespace ukmd::pipeline {

// How the part graph used by pose variation (the reference's precomputed SSTK graph, §1.2,
// §1.5) is rebuilt from raw geometry.
enum class PreGraphMethod : uint8_t {
  kSampled,   // §1.7-style: min point distance of surface samples < pre_graph_threshold
  kSstkMesh,  // §1.2 SSTK rules on exact triangle-triangle mesh distances (slower)
};

struct SstkParams {              // SSTK precompute defaults (§1.2); lengths, absolute (useRelativeDist off)
  double min_dist = 0.001;       // distances below this count as 0
  double max_dist = 0.05;        // pairs whose AABBs are farther apart are not measured
  double min_conn_dist = 0.001;  // direct edge when d < this
  double max_conn_dist = 0.05;   // component linking when some pair is closer than this
};

struct LoadConfig {
  std::string category;  // expected meta.json model_cat; empty accepts any
  uint64_t seed = 0;     // every random choice derives from this (per-shape streams)

  // §1.5 pose variation
  int pose_level = 5;                   // L in 0..5: offsets drawn from [0.2 L min, 0.2 L max]
  bool random_up_rotation = false;      // G3: rotate each shape by U(0, 2pi) about world +Y
  bool fix_slider_child_centre = true;  // G5: a slider-carried part keeps its own centre
  PreGraphMethod pre_graph = PreGraphMethod::kSampled;
  double pre_graph_threshold = 0.1;  // kSampled edge threshold
  int pre_graph_samples = 2048;      // kSampled points per part
  SstkParams sstk;                   // kSstkMesh thresholds

  // §1.4 root labelling
  int root_samples = 1000;
  double root_band = 0.05;                  // fraction of the shape height above its lowest point
  bool relabel_roots_after_filter = false;  // parity: keep the labels of the unfiltered shape

  // §1.6 filtering
  int filter_samples = 2048;
  double small_part_ratio = 0.15;

  // §1.7 geometric graph
  int graph_samples = 4096;
  double graph_threshold = 0.1;
  bool graph_fresh_samples = true;        // parity: new samples for every pair (cost n^2)
  bool graph_fallback_all_parts = false;  // G24: fallback edge to the nearest of all parts

  // §2 joints
  int part_points = 1024;    // M and B cloud sizes
  int base_neighbours = 10;  // top neighbours (by mesh area) pooled for B
  int base_pool_samples = 4096;
  float base_box_tolerance = 0.001f;
  bool compute_contacts = true;   // §2.6
  double contact_fraction = 0.1;  // K = int(part_points * contact_fraction) = 102
  double contact_step = 0.002;

  // Bad-input policy
  bool unknown_joint_as_static = false;  // parity maps any unknown `joint` to static; default skips
  bool keep_meshes = true;               // keep each part's merged mesh in the Dataset

  // Throws std::invalid_argument for out-of-range values (e.g. pose_level outside 0..5).
  void validate() const;
};

}  // namespace ukmd::pipeline
