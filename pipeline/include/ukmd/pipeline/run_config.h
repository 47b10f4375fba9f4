// RunConfig: every knob of a whole-category run (METHOD.md §3, §5, §6, §7) in one typed
// table, built by a tool (ukmd-run) and passed by const&. Libraries never read argv or env.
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

#include <nlohmann/json.hpp>

#include "ukmd/pipeline/load_config.h"
#include "ukmd/pipeline/motion_config.h"
#include "ukmd/pipeline/motion_range.h"

namespace ukmd::pipeline {

// §3 initial embedding (rigid pairwise alignment) and clustering.
struct GroupingConfig {
  int points = 1024;              // points of each cloud used by the fit (first rows of M, B) [C]
  int restarts = 4;               // phi0 in {0, pi/2, pi, 3pi/2} [C]
  int epochs = 700;               // pre_annotate_transformation_max_epoch [C], [S]
  double lr = 0.005;              // pre_annotate_optim_learning_rate [C]
  bool warm_start_translations = true;  // [C] quirk: u, v carry over between restarts
  int converge_window = 0;        // fast: stop a restart when its loss improved by less than
  double converge_tol = 0;        //   converge_tol (relative) over converge_window epochs
  int min_epochs = 0;             // never stop a restart before this many epochs
  double amplifier = 1000;        // recon_error_amplifier [C]
  double mismatch_penalty = 10;   // +10 when point-component counts differ [C]; [P]: similarity 0
  int cluster_size = 16;          // joint_cluster_size [C], [P]
};

// G8 target sampling weights (§5.3).
enum class SamplingWeights : uint8_t {
  kSoftmaxExp,   // [C] p = softmax(exp(-d / temperature))
  kExp,          // [P] p proportional to exp(-d)
};

// §5 outer loop.
struct IterationConfig {
  int iterations = 6;             // annotate_max_iteration [C]: it = 0..5
  int targets = 5;                // k: annotate_group_size 6 = 1 + k [C], [P]; [S] says group size 4
  int validation_targets = 16;    // min(17, special_annotate_group_size 24) - 1 [C]
  int greedy_last = 2;            // `greedy` when it >= iterations - greedy_last [C]
  SamplingWeights sampling = SamplingWeights::kSoftmaxExp;  // G8
  double sampling_temperature = 10;  // d / 10 [C]
  bool train_after_iteration0 = false;  // G11: [C] never trains on the it = 0 errors
};

// §5.1, §5.4 encoder training (one encoder per motion type, G10).
struct EncoderTrainConfig {
  int epochs = 150;               // encoding_training_max_epoch [C]
  double lr = 0.04;               // encoding_training_learning_rate [C], [S]
  int batch = 16;                 // sources per Adam step [C]
  int chunk = 64;                 // encode chunk (BN batch statistics), global index order [C]
  int points = 1024;              // points per cloud fed to the encoder (M and B each) [C]
  bool paper_variant = false;     // G37: [S] table without BN + LReLU after the last point layer
  int enc_dim = 48;               // [C], [P]
};

// §6.4: how a joint's type is chosen from its two validations (rotation wins every tie).
enum class TypeChoice : uint8_t {
  kConfidence,         // [C] C_rot >= C_trans at valid_error (50): both saturate there, so the
                       // finer bins decide (Knife's sliding blades came out hinges)
  kStrictConfidence,   // the confidences recounted at type_valid_error; [C]'s rule when both 0
  kStrictCount,        // the counts of validation errors below type_valid_error (no bins)
  kBestQuarter,        // the mean of the best quarter of each type's validation errors
  kBestQuarterAdjusted,  // the same, less each type's small-motion prior (resolve.h)
};

// G7 forced-static override (§6.5).
enum class ForcedStatic : uint8_t {
  kPartZero,      // [C] largest_as_static labels filtered part index 0 (the index never updates)
  kLargestArea,   // [P] corrected: the part with the largest mesh surface area
  kNone,
};

// §6.2: how resolve ranks one type's iterations for a joint.
enum class IterationChoice : uint8_t {
  kGroupLoss,       // [C] the smallest E_g of the annotation fit
  kValidationHalf,  // the smallest mean of the better half of the validation errors
};

// §6.2 - §6.5. These act only after the last checkpoint, so `--resume` may change them.
struct ResolveConfig {
  // §6.2 deviations, measured on the same fits of 10 categories (README "ukmd-run"): E_g is
  // not comparable across iterations (each fit has its own 5 targets), while every
  // iteration's validation covers the same 16 cluster members; and the embedding-sampled
  // targets of it >= 1 were often worse than it = 0's nearest ones (fast profile).
  // Mean axis error 14.1 -> 11.0 degrees, pivot 10.9 -> 9.8 %. Parity: kGroupLoss, 1.
  IterationChoice iteration_choice = IterationChoice::kValidationHalf;
  int first_iteration = 0;        // it* among it >= this; [C resolve.py] 1
  RangeConfig range;              // valid error 50, lambda1 = 2, lambda2 = 1, N_bin > 2 [C]
  double k3 = 1, k4_moving = 3, k5_base = 10;  // lambda3, lambda4 (moving / base) [C]
  bool force_most_movable = true; // override 1 [C]
  bool force_most_static = true;  // override 2 [C]
  // Ground contact: a part that touches the bottom of the shape (§1.4 root) has its static
  // score, and a part that does not its movable score, multiplied by this before the static
  // test and the overrides. Why: an object stands on the part that does not move, and the
  // confidences of a two-part shape's two joints describe the same relative motion, so
  // without it the larger part is called static (Knife blades, Faucet frames). 1: [C].
  double root_static_weight = 2;
  // override 3, G7. Default none, not parity: overrides 1 and 2 already leave every shape one
  // moving and one static part, and a third one contradicts them where the moving part is
  // the first listed or the larger. Same fits, type accuracy without static parts: Knife
  // 0.00 part_zero (every blade forced static), 0.38 largest_area, 0.38 none; synthetic
  // laptops 1.00 part_zero, 0.00 largest_area (the lid with its screen has more area), 1.00 none.
  ForcedStatic forced_static = ForcedStatic::kNone;
  int sigma_samples = 1000;       // samples of part j for sigma_j and the eval diagonal (G32)
  // §6.4 type choice (TypeChoice); type_valid_error is the stricter valid error of the
  // kStrict* rules. README "Resolve" has the measurements behind the default.
  TypeChoice type_choice = TypeChoice::kBestQuarterAdjusted;
  double type_valid_error = 10;
  // A hinge part rotationally symmetric about one box axis (symmetry.h: a knob, a turntable)
  // gets that axis through its box centre: turning about it changes no geometry, so the fit's
  // own axis is arbitrary there (Microwave turntables came out 60-90 degrees off). A round lid
  // hinged at its rim would be mislabelled. Not in the paper or the code ([C]: false).
  bool symmetric_hinge_axis = true;
  // The error scale of trust's fit factor, exp(-q / scale) (resolve.h joint_trust). 40: on
  // the shared categories 43 % of the moving answers are then above the trust line, 94 % of
  // them right, against 64 % of the rest (20: 23 % above, 98 % right).
  double trust_fit_scale = 40;
  // > 0: after the type rule, a type whose motion over its own fitted range carries at least
  // this share more of the part through the rest of its shape than the other type's does is
  // replaced by the other (clearance.h range_blocked_fraction). Why: a drawer's hinge fit can
  // reconstruct its targets by turning it 90 degrees through its carcass. 0: off ([C]).
  double type_blocked_margin = 0;
};

// §7 evaluation set-up that the run records.
struct SplitConfig {
  double train_fraction = 0.6;    // §1.8 60/40 split of shapes [C]
  uint64_t seed = 0;              // the split's own seed (G6: [C] is unseeded)
};

struct RunConfig {
  std::string profile = "paper";  // "paper" | "fast": which defaults this started from
  uint64_t seed = 0;              // every random choice derives from this (G19)
  LoadConfig load;
  GroupingConfig grouping;
  IterationConfig iteration;
  EncoderTrainConfig encoder;
  MotionProfile motion_profile = MotionProfile::Paper;  // MotionConfig::make(type, this)
  int motion_epochs = 0;          // > 0 overrides both types' epochs and validation epochs
  // Box-held axes and the slider clearance gate (MotionConfig; README "Motion optimisation"
  // has the measurements). true is not parity: the released code optimises both axes freely.
  bool motion_slider_box_axes = true;   // MotionConfig::slider_box_axes
  bool motion_slider_clearance = true;  // MotionConfig::slider_clearance (needs slider_box_axes)
  bool motion_hinge_box_axes = true;    // MotionConfig::hinge_box_axes
  ResolveConfig resolve;
  SplitConfig split;

  // The defaults of a profile ("paper" or "fast"); throws std::invalid_argument otherwise.
  static RunConfig make(const std::string& profile);
  // The motion configuration of a type, with motion_epochs and the seed applied.
  MotionConfig motion(MotionType type) const;
  // Throws std::invalid_argument for out-of-range values.
  void validate() const;
};

// The sizes of `ukmd-run --demo` (and of the end-to-end accuracy test), applied on top of a
// profile: 8 cluster members (8 validation targets), iteration 0 and one embedding
// iteration, a small encoder schedule; with the fast profile 6 synthetic laptops run in
// about 1.5 minutes at 2 threads.
void apply_demo_sizes(RunConfig& c);

// Expected work of each checkpointed step of a run on `joints` joints, for the progress
// fraction (and the ETA drawn from it): [0] the grouping, then it0 rotation, it0 translation,
// it1 rotation, ... (1 + 2 * iterations entries). The unit is one point-to-point distance of
// a pair-epoch's brute-force nearest neighbours (points x points per cloud pair). A motion
// step counts its fit (every initialisation and pre-align option, the fast profile's coarse
// phase and pruning), then, where it trains, its encoder (dense-layer flops, converted at
// kEncoderFlopsPerUnit), then its validation, in the order they run. Convergence stops are
// taken to end a run half-way between min_epochs and epochs. Checked against stage times
// measured on Bucket at 2 threads (tests/pipeline/run.test.cpp).
struct StepWork {
  double fit = 0, encoder = 0, validation = 0;  // the grouping is all `fit`
  double total() const { return fit + encoder + validation; }
};
std::vector<StepWork> run_step_work(const RunConfig& c, int joints);
inline constexpr double kEncoderFlopsPerUnit = 30;

nlohmann::json run_config_to_json(const RunConfig& c);
// Overrides the fields `j` names; unknown keys or wrongly typed values throw
// std::invalid_argument("[pipeline] config: ...").
void apply_run_config_json(const nlohmann::json& j, RunConfig& c);

}  // namespace ukmd::pipeline
