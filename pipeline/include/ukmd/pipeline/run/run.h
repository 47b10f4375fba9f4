// The whole method on one category folder, end to end (METHOD.md §1 - §6, §8):
//   load (dataset.h) -> grouping (§3, grouping.h) -> for it = 0 .. iterations-1, for each type
//   (rotation, then translation): targets (it 0: the first k cluster members; it >= 1: sampled
//   with that type's encoder, §5.3), motion fit (§4, motion.h), encoder training (§5.4, it >= 1),
//   validation against the whole cluster (§6.1) -> resolve (§6.2 - §6.5, resolve.h) -> output.
// Output folder:
//   shapes/<shape id>.json   per part: prediction and ground truth, shape frame (README "Output")
//   run.json                 configuration, seed, versions, counts, drops, timing per stage
//   checkpoints/             config.json, grouping.json, it<k>_<type>.json (+ .encoder): one per
//                            stage and iteration, written atomically (temp file + rename)
// Resume: a run restarted with resume = true loads every checkpoint present and computes the
// rest; every random choice derives from cfg.seed by stage, so the final output equals that of
// an uninterrupted run (timings aside). Loading is recomputed (it is deterministic).
// Frames: everything is in the shape frame of the loaded (pose-perturbed) shape.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "ukmd/engine/check.h"
#include "ukmd/pipeline/load/dataset.h"
#include "ukmd/pipeline/run/run_config.h"
#include "ukmd/pipeline/run/work_share.h"

namespace ukmd::pipeline {

struct RunProgress {
  std::string stage;            // "load", "grouping", "rotation", "translation", "<type> encoder"
                                // (its training), "resolve"
  int iteration = -1;           // for the motion stages
  int step = 0, steps = 0;      // checkpointed steps: this one, all
  int64_t done = 0, total = 0;  // within this step (pairs, groups)
  double fraction = 0;          // of the whole run, estimated by work
  std::string category;         // run_categories: "<name> <i>/<n>"; empty for a single category
};

struct RunOptions {
  bool resume = false;  // continue from the checkpoints in `out`
  bool force = false;   // replace an existing run in `out`
  // Test hook: stop (return completed = false) after this many checkpoints were written by
  // this call; < 0 never.
  int stop_after_checkpoints = -1;
  std::function<void(const RunProgress&)> progress;  // called on the calling thread
  std::function<void(const std::string&)> log;       // one line, no newline
  // Several processes (MPI ranks) sharing the run: each computes its share of every stage's
  // pairs and joints, all gather the results, rank 0 alone writes. Progress and log are
  // called on every rank; launchers set them on rank 0 only.
  WorkShare share;
};

// One stage of a run (load, grouping, it<i>_<type>, resolve): its wall seconds and the
// pair-epochs its fits ran (0 for a stage without fits). A motion stage also splits its seconds
// by phase (rank 0's): "pre-align" (of the fits' targets), "fit" (the rest of the fits),
// "validation", "encoder".
struct StageTime {
  std::string stage;
  double seconds = 0;
  int64_t pair_epochs = 0;
  std::vector<std::pair<std::string, double>> parts;
};

struct RunSummary {
  bool completed = false;
  int checkpoints_written = 0, checkpoints_loaded = 0;
  int shapes = 0, parts = 0, joints = 0;
  double seconds = 0;
  std::vector<StageTime> stages;  // in run order, also those of earlier sessions of a resumed run
};

// The stage table a completed run prints and writes to run.json ("stages"): stage, seconds,
// share of the total, pair-epochs per second.
std::string stage_table(std::span<const StageTime> stages);

// Thrown when `out` holds a run and neither resume nor force is set, or when resuming with a
// configuration or input that differs from the checkpointed one.
struct OutputExists : InputError {
  using InputError::InputError;
};

// Runs (or resumes) the method on `input` into `out`. Throws InputError for unusable input,
// OutputExists as above, std::invalid_argument for a bad cfg.
RunSummary run_category(const std::filesystem::path& input, const std::filesystem::path& out, const RunConfig& cfg,
                        const RunOptions& opt = {});

// A folder of categories (category_folders, dataset.h) run one after another, each into
// out/<category name> exactly as run_category would (each resumable on its own). `only`, when
// not empty, names the categories to run (folder names); an unknown name throws InputError.
// A category that fails (bad input, fewer than 2 joints) is recorded with its error and the
// rest go on. out/sweep.json (written first, updated after each category) holds the input, the
// categories and each one's outcome, so `resume` needs no input: sweep_input(out) reads it.
struct CategoryOutcome {
  std::string name;           // folder name
  std::filesystem::path out;  // out/<name>
  bool completed = false;
  std::string error;  // why it failed (empty when completed)
  RunSummary summary;
};
std::vector<CategoryOutcome> run_categories(const std::filesystem::path& root, const std::filesystem::path& out,
                                            const RunConfig& cfg, const RunOptions& opt,
                                            const std::vector<std::string>& only = {});

// The input root and categories of a sweep in `out`; nullopt when `out` holds no sweep.json.
struct SweepInput {
  std::filesystem::path root;
  std::vector<std::string> categories;
};
std::optional<SweepInput> sweep_input(const std::filesystem::path& out);

// The input folder and configuration checkpointed in `out` (for resuming with no arguments).
// Throws InputError when `out` holds none.
std::pair<std::filesystem::path, RunConfig> checkpointed_run(const std::filesystem::path& out);

// The dataset exactly as run_category loads it for `cfg` (cfg.load with cfg.seed): the same
// input and configuration give the same posed shapes (for tools that need a run's geometry).
Dataset load_run_dataset(const std::filesystem::path& input, const RunConfig& cfg);

}  // namespace ukmd::pipeline
