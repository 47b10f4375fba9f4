// Fixtures shared by the dataset-loading tests: a scratch folder removed on scope exit, a
// snapshot of a folder's files (to prove the loader writes nothing), and a hand-built shape whose
// joints, moving groups, bases and boxes are known.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <string>

#include "ukmd/pipeline/load/synthetic.h"
#include "ukmd/pipeline/run/run_config.h"

namespace ukmd::pipeline::testing {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path;
  TempDir() {
    std::random_device rd;
    path = fs::temp_directory_path() / ("ukmd-pipeline-test-" + std::to_string(rd()) + "-" +
                                        std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

// path -> (size, mtime) of every file below `root`.
inline std::map<std::string, std::pair<uintmax_t, int64_t>> snapshot(const fs::path& root) {
  std::map<std::string, std::pair<uintmax_t, int64_t>> out;
  for (const auto& e : fs::recursive_directory_iterator(root))
    if (e.is_regular_file())
      out[e.path().string()] = {e.file_size(), static_cast<int64_t>(e.last_write_time().time_since_epoch().count())};
  return out;
}

// max |A - B| over all coordinates, as a plain loop (GCC 12 warns falsely inside Eigen's
// AVX-512 max-reduction under -march=native).
inline float max_abs_diff(const Points& A, const Points& B) {
  if (A.rows() != B.rows()) return std::numeric_limits<float>::infinity();
  float m = 0.0f;
  for (Eigen::Index i = 0; i < A.rows(); ++i)
    for (int k = 0; k < 3; ++k) m = std::max(m, std::abs(A(i, k) - B(i, k)));
  return m;
}

inline void write_text(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

// A "crane": a large floor slab (root, static), a post standing on it (hinge about +Y through the
// post's axis) and an arm on top of the post (hinge about +X at the post top), far from the slab.
// Geometric graph: slab - post - arm, so the post is a non-root cut vertex that carries the arm.
//   entry 0 slab  [-0.5, 0, -0.5] - [0.5, 0.1, 0.5]
//   entry 1 post  [-0.05, 0.1, -0.05] - [0.05, 0.9, 0.05]
//   entry 2 arm   [-0.05, 0.9, -0.04] - [0.55, 0.98, 0.04]
inline SynthShape crane_shape(const std::string& id = "500001") {
  SynthShape s;
  s.id = id;
  s.category = SynthCategory::kCabinet;
  SynthEntry slab;
  slab.name = "slab";
  slab.joint = "heavy";
  slab.pieces.emplace_back("slab", box_mesh({-0.5f, 0.0f, -0.5f}, {0.5f, 0.1f, 0.5f}));
  SynthEntry post;
  post.name = "post";
  post.joint = "hinge";
  post.origin = Vec3d(0.0, 0.0, 0.0);
  post.direction = Vec3d::UnitY();
  post.limit_a = -90;
  post.limit_b = 90;
  post.pieces.emplace_back("post", box_mesh({-0.05f, 0.1f, -0.05f}, {0.05f, 0.9f, 0.05f}));
  SynthEntry arm;
  arm.name = "arm";
  arm.joint = "hinge";
  arm.origin = Vec3d(0.0, 0.94, 0.0);
  arm.direction = Vec3d::UnitX();
  arm.limit_a = -30;
  arm.limit_b = 30;
  arm.pieces.emplace_back("arm", box_mesh({-0.05f, 0.9f, -0.04f}, {0.55f, 0.98f, 0.04f}));
  s.entries = {slab, post, arm};
  return s;
}

// The fast profile at the sizes of a few-second end-to-end run on a tiny synthetic collection.
inline RunConfig tiny_run_config(uint64_t seed) {
  RunConfig c = RunConfig::make("fast");
  c.seed = seed;
  c.load.part_points = 128;
  c.load.graph_samples = 256;
  c.load.pre_graph_samples = 256;
  c.load.filter_samples = 256;
  c.load.base_pool_samples = 512;
  c.grouping.points = 32;
  c.grouping.epochs = 30;
  c.grouping.cluster_size = 4;
  c.iteration.iterations = 2;
  c.iteration.targets = 2;
  c.iteration.validation_targets = 4;
  c.encoder.epochs = 1;
  c.encoder.points = 16;
  c.encoder.chunk = 64;
  c.motion_epochs = 40;
  return c;
}

}  // namespace ukmd::pipeline::testing
