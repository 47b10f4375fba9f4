// RunConfig: every knob of a whole-category run (METHOD.md §3, §5, §6, §7) in one typed
// table, built by a tool (ukmd-run) and passed by const&. Libraries never read argv or env.
// Each stage's own config sits beside the stage (LoadConfig load_config.h, GroupingConfig
// grouping.h, EncoderTrainConfig embedding.h, MotionConfig motion_config.h, ResolveConfig
// resolve.h); this header gathers them with the outer loop's and the split's.
// Two profiles:
//   paper  the released code's schedule exactly (xxh43/UKMD @cfcf14b, the [C] values of §11):
//          N^2 pre-train pairs x 4 restarts x 700 epochs at 1024 points, 6 iterations, encoders
//          trained 150 epochs on 2048-point inputs, paper-profile motion fits.
//   fast   the same method with less work: coarse point counts, fewer epochs with a convergence
//          stop, fewer iterations and a smaller encoder schedule (values in run_config.cpp).
// Every place where paper and code disagree (§10, §11.1) is an option whose default is the
// code's behaviour ("parity"); README.md "ukmd-run" has the full defaults table with sources.
// JSON: run_config_to_json writes every field; apply_run_config_json overrides the fields it
// names (unknown keys throw std::invalid_argument naming the key).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "ukmd/pipeline/grouping/embedding.h"
#include "ukmd/pipeline/grouping/grouping.h"
#include "ukmd/pipeline/load/load_config.h"
#include "ukmd/pipeline/motion/motion_config.h"
#include "ukmd/pipeline/motion/motion_range.h"
#include "ukmd/pipeline/resolve/resolve.h"

namespace ukmd::pipeline {

// §5 outer loop.
struct IterationConfig {
  int iterations = 6;           // annotate_max_iteration [C]: it = 0..5
  int targets = 5;              // k: annotate_group_size 6 = 1 + k [C], [P]; [S] says group size 4
  int validation_targets = 16;  // min(17, special_annotate_group_size 24) - 1 [C]
  int greedy_last = 2;          // `greedy` when it >= iterations - greedy_last [C]
  SamplingWeights sampling = SamplingWeights::kSoftmaxExp;  // G8
  double sampling_temperature = 10;                         // d / 10 [C]
  bool train_after_iteration0 = false;                      // G11: [C] never trains on the it = 0 errors
};

// §7 evaluation set-up that the run records.
struct SplitConfig {
  double train_fraction = 0.6;  // §1.8 60/40 split of shapes [C]
  uint64_t seed = 0;            // the split's own seed (G6: [C] is unseeded)
};

struct RunConfig {
  MotionProfile profile = MotionProfile::Paper;  // which defaults this started from
  uint64_t seed = 0;                             // every random choice derives from this (G19)
  LoadConfig load;
  GroupingConfig grouping;
  IterationConfig iteration;
  EncoderTrainConfig encoder;
  MotionProfile motion_profile = MotionProfile::Paper;  // MotionConfig::make(type, this)
  int motion_epochs = 0;                                // > 0 overrides both types' epochs and validation epochs
  // Box-held axes and the slider clearance gate (MotionConfig; bench/RESULTS.md "Box-held axes"
  // has the measurements). true is not parity: the released code optimises both axes freely.
  bool motion_slider_box_axes = true;         // MotionConfig::slider_box_axes
  bool motion_slider_clearance = true;        // MotionConfig::slider_clearance (needs slider_box_axes)
  bool motion_slider_ybox_axes = true;        // MotionConfig::slider_ybox_axes (needs slider_box_axes)
  double motion_slider_distinct_degrees = 1;  // MotionConfig::slider_distinct_degrees
  bool motion_hinge_box_axes = true;          // MotionConfig::hinge_box_axes
  // MotionConfig::validation_pair_stop; only where validation stops on convergence (fast).
  bool motion_validation_pair_stop = true;
  int motion_validation_full_epochs = -1;  // MotionConfig::validation_full_epochs (-1: the profile's)
  int motion_full_epochs = -1;             // MotionConfig::full_epochs (-1: the profile's)
  int motion_prune_epochs = -1;            // MotionConfig::prune_epochs (-1: the profile's; 0: off)
  bool motion_coarse_stop = true;          // MotionConfig::coarse_stop; only where runs stop (fast)
  int motion_select_pairs = 0;             // MotionConfig::select_pairs (0: E_g, the reference)
  ResolveConfig resolve;
  SplitConfig split;

  // The defaults of a profile; by name ("paper" or "fast"), std::invalid_argument otherwise.
  static RunConfig make(MotionProfile profile);
  static RunConfig make(const std::string& profile) { return make(profile_from_name(profile)); }
  // The motion configuration of a type, with motion_epochs and the seed applied.
  MotionConfig motion(MotionType type) const;
  // Throws std::invalid_argument for out-of-range values.
  void validate() const;
};

// The sizes of `ukmd-run --demo` (and of the end-to-end accuracy test), applied on top of a
// profile: 8 cluster members (8 validation targets), iteration 0 and one embedding
// iteration, a small encoder schedule; with the fast profile 6 synthetic laptops run in
// about a minute at 2 threads.
void apply_demo_sizes(RunConfig& c);

// Expected work of each checkpointed step of a run on `joints` joints, for the progress
// fraction (and the ETA drawn from it): [0] the grouping, then it0 rotation, it0 translation,
// it1 rotation, ... (1 + 2 * iterations entries). The unit is one point-to-point distance of
// a pair-epoch's brute-force nearest neighbours (points x points per cloud pair). A motion
// step counts its fit (every initialisation and pre-align option, the fast profile's coarse
// phase and pruning), then, where it trains, its encoder (dense-layer flops, converted at
// kEncoderFlopsPerUnit), then its validation, in the order they run. Convergence stops are
// taken to end a run half-way between min_epochs and epochs. Checked against stage times
// measured on Bucket at 2 threads (tests/pipeline/run/run.test.cpp).
struct StepWork {
  double fit = 0, encoder = 0, validation = 0;  // the grouping is all `fit`
  double total() const { return fit + encoder + validation; }
};
std::vector<StepWork> run_step_work(const RunConfig& c, int joints);
inline constexpr double kEncoderFlopsPerUnit = 30;

// Whether a resumed run may change a key: declared key by key beside the key itself in the
// configuration visitor (run_config.cpp); today the resolve keys, which act only after the
// last checkpoint.
enum class Resume : uint8_t { kFixed, kMayChange };

// The keys whose values differ between two configurations, in visitor order, with both values
// as JSON text and whether a resumed run may change the key.
struct ConfigDifference {
  std::string key, was, now;
  bool may_change_on_resume = false;
};
std::vector<ConfigDifference> config_differences(const RunConfig& was, const RunConfig& now);

nlohmann::json run_config_to_json(const RunConfig& c);
// Overrides the fields `j` names; unknown keys or wrongly typed values throw
// std::invalid_argument("[pipeline] config: ...").
void apply_run_config_json(const nlohmann::json& j, RunConfig& c);

// For a checkpoint's stored configuration `j`: the keys added since earlier versions wrote
// checkpoints (motion.slider_ybox_axes, resolve.symmetric_full_turn, nfold_symmetric_axis,
// range_best_quarter, range_extension, contact_pivot_spread, contact_axis_elongation,
// support_footprint) that `j` lacks take the value those versions ran with (off), not today's
// default: a resumed run goes on with the fits and the resolution it was computed with, unless
// `--config` sets such a resolve key anew.
void apply_keys_absent_from(const nlohmann::json& j, RunConfig& c);

}  // namespace ukmd::pipeline
