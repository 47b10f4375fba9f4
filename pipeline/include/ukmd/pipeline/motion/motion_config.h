// Typed configuration of the motion optimisation (METHOD.md §4, §6.1, §11): loss weights,
// schedules, initialisation families, term switches (for ablations) and the two profiles.
//   paper  the released code's epochs, restarts and initialisations exactly (§11 values).
//   fast   the same model and loss, less work: early stop on convergence, a coarse phase on
//          point subsets, and pruning of poor initialisations after it. It must reach the
//          same answers (tests/pipeline/motion/motion.test.cpp compares the two).
// Every default carries its provenance ([C file] = released code, [P]/[S] = paper); the
// weights differ per motion type, so build a config with MotionConfig::make(type, profile).
#pragma once

#include <cstdint>
#include <numbers>
#include <stdexcept>
#include <string>
#include <string_view>

#include "ukmd/pipeline/load/mobility.h"  // MotionType: kRotation = hinge, kTranslation = slider

namespace ukmd::pipeline {

// The one profile enum: a run's defaults (RunConfig::profile) and the motion schedule
// (MotionConfig::profile) both take it. Names "paper" and "fast".
enum class MotionProfile { Paper, Fast };
inline const char* profile_name(MotionProfile p) { return p == MotionProfile::Fast ? "fast" : "paper"; }
// "paper" or "fast"; anything else throws std::invalid_argument naming it.
inline MotionProfile profile_from_name(std::string_view name) {
  if (name == "paper") return MotionProfile::Paper;
  if (name == "fast") return MotionProfile::Fast;
  throw std::invalid_argument("[pipeline] unknown profile '" + std::string(name) + "' (paper | fast)");
}

// Loss terms that can be switched off (ablations). Reconstruction always stays on.
struct MotionTerms {
  bool small_motion = true;   // L_small  (§4.6/4.7)
  bool local_align = true;    // L_local
  bool collision = true;      // L_col, along the swept path, relative to the rest pose
  bool detach = true;         // L_det: contact detachment (hinge) / box detachment (slider)
  bool center_detach = true;  // L_cdet (hinge only)
  bool deform = true;         // L_def
};

// Parameter groups that may be frozen (ablations, and the peer-benchmark proxy problem,
// which optimises the joint alone). Frozen parameters keep their initial value (0).
struct MotionFreedoms {
  bool local = true;   // l
  bool global = true;  // phi, g
  bool deform = true;  // p_m, p_b
};

struct MotionWeights {
  // §4.6 hinge [C compute_motion_rotation.py] / §4.7 slider [C compute_motion_translation.py]
  double small = 0.001;      // both types (primary_range_encouragement_weight)
  double small_tau = 0;      // tau_theta = pi (hinge), tau_d = 1.0 (slider)
  double local = 0;          // 0.0025 (hinge), 0.005 (slider)
  double collision = 0;      // 0.01 (hinge), 0.5 (slider)
  double detach = 0;         // 0.01 (hinge), 0.5 (slider)
  double center_detach = 0;  // 5.0 (hinge); unused for sliders
  double deform = 0.001;     // both types, times the mean of the 6 parameters
  // Geometry constants of §4.5 [C compute_common.py].
  double collision_margin = 0.001;           // inner margin of the penetration depth (keeps its jump)
  int contact_k = 10;                        // hinge detachment: k smallest contact distances
  double contact_r = 0.01;                   // subtract r*k = 0.1 [C] (the paper subtracts r)
  int box_detach_k = 50;                     // slider detachment: k smallest squared outside distances
  int path_samples = 10;                     // fractions i/n for i = 1..n-1, then the extra /n
  double deform_lo = -0.4, deform_hi = 2.0;  // per-face displacement clamp, times z_a
};

// Pre-alignment about +Y (§4.2, [C compute_common.py:global_pre_align]).
struct PreAlignConfig {
  int epochs = 700;          // global_pre_align_max_iteration
  double lr = 0.01;          // restarts
  double refine_lr = 0.008;  // option 2 joint refinement
  int restarts = 4;          // phi0 in {0, pi/2, pi, 3pi/2}
  // fast profile: stop a restart once its loss improved by less than rel_tol (relative) over
  // `window` steps; 0 disables (paper).
  int window = 0;
  double rel_tol = 0;
  bool operator==(const PreAlignConfig&) const = default;
};

struct MotionConfig {
  MotionType type = MotionType::kRotation;
  MotionProfile profile = MotionProfile::Paper;
  MotionWeights w;
  MotionTerms terms;
  MotionFreedoms free;
  PreAlignConfig prealign;

  double lr = 0.008;            // motion and validation lr [C], [S]; constant (the scheduler is
                                // built but never stepped, §4.8)
  int epochs = 800;             // 800 hinge (rotation_training_max_epoch), 1501 slider
                                // (translation_training_max_epoch; [S] says 800, G36)
  int validation_epochs = 800;  // same as epochs (§6.1)
  // Hinge: pre-align options 1 and 2 (30 runs); slider: option 1 only (§4.8).
  bool prealign_option1 = true;
  bool prealign_option2 = true;
  int hinge_axes = 3, hinge_pivots = 5;  // initial axes x pivots (§4.8)
  int slider_axes = 2;
  // Slider direction: optimised from the 2 longest axes of the moving part's Y-aligned box
  // (false, the reference), or held at each of the 3 axes of its minimum-volume box in turn,
  // the best E_g kept (true). Free, the direction tilts towards where the targets' parts sit:
  // a local translation perpendicular to it costs 0.005 |l|, tilting costs nothing.
  bool slider_box_axes = false;
  // With slider_box_axes: skip the held axes along which the part cannot slide without
  // passing through the rest of its shape (MotionJoint::axis_blocked, clearance.h): an axis
  // is tried only when its blocked share is <= clearance_ratio (least share + clearance_floor).
  // The reconstruction then chooses among the free axes. Why: a drawer held at a
  // perpendicular axis can reconstruct targets whose drawers sit higher or lower and win on
  // E_g by a small margin; that axis drives it into the carcass or the next drawer.
  bool slider_clearance = false;
  // With slider_box_axes: the held directions are the axes of the moving part's Y-aligned box
  // (the reference's initial axes) first, then the minimum-volume box axes more than 1 degree
  // from all of those (motion_init.h slider_held_axes). Why: a drawer with a handle or an open
  // top, or a tapered blade, gets a minimum-volume box pitched 2-9 degrees off its runners,
  // and the local translation absorbs most of the tilt, so the two directions reconstruct
  // about equally and the first held wins; a part that slides at a pitch keeps its own box's.
  bool slider_ybox_axes = false;
  // With slider_ybox_axes: a minimum-volume box axis is held as well only when it lies more
  // than this many degrees from every Y-aligned box axis. The pitch a handle, an open top or
  // a taper gives the minimum-volume box reaches 9.2 degrees on the shared data's sliders that
  // run along an upright-box axis, and such a pitched axis won the fit on a blade and three
  // drawers (2.3-6 degrees off); 10 holds those out, but the blade's slider fit then explains
  // fewer targets and it is typed hinge (bench/RESULTS.md), so the default stays 1 and
  // ResolveConfig::slider_upright_degrees reports the upright axis instead.
  double slider_distinct_degrees = 1.0;
  // Hinge axes held at their initial values (the moving part's Y-aligned box axes, every
  // pivot and pre-align option as usual): only the pivot and the per-target values are
  // optimised, and the best E_g over the held axes wins. Free (false, the reference), the
  // axis can drift to an oblique direction that the deformers and alignments make up for.
  bool hinge_box_axes = false;
  double clearance_ratio = 2.0, clearance_floor = 0.01;

  // Hinge pivot re-centring every this many epochs (0: off, the reference). Not in [C]: the
  // local translation l makes the pivot a flat valley of the reconstruction, which Adam barely
  // travels; the jump (motion.cpp recentre_pivot) moves c and every l_t together so that no
  // point moves, to where sum_t |l_t| is least, and is kept only if the whole loss does not
  // rise. Synthetic door: the pivot 16.6% of the diagonal off without it.
  int pivot_recentre_every = 50;

  // Which run of a group wins (§4.8): 0, the least E_g, the mean over all k targets (the
  // reference); m in (0, k): the least mean of the run's m smallest pair losses, both where
  // the fast profile keeps its best runs after the coarse phase and in the final choice. Why:
  // a group's targets are the source's nearest joints by a rigid alignment, and one of them
  // may be another kind of part (a shelf among a drawer's targets, a flap hinged at its
  // bottom edge among side-hinged doors); the mean lets the run that explains that one
  // target best win over the run that explains the others.
  int select_pairs = 0;

  // G18: the reference averages over all G groups of a batch, which scales each group's
  // gradients by 1/G; Adam only sees that through eps. We optimise each group on its own
  // (mean over its k pairs) and reproduce the batch exactly by eps_scale = G (Adam with
  // loss/G equals Adam with eps*G). Default 1: per-group normalisation (documented deviation).
  double eps_scale = 1.0;

  // ---- fast profile only (ignored by paper) ----
  int coarse_points = 0;  // > 0: the first coarse_epochs use this many points per cloud
  int coarse_epochs = 0;
  int keep_inits = 0;  // > 0: after the coarse phase keep the best few runs per group
  // > 0 (with coarse_epochs > prune_epochs): after this many coarse epochs only the best
  // prune_keep runs per group go on through the rest of the coarse phase. Why: the coarse
  // phase over all 30 hinge initialisations is the largest part of a hinge stage. Off in both
  // profiles: at 100 / 9 every part keeps its type on the shared categories, but Faucet's and
  // Stapler's axis and pivot errors move by more than the speed work allows (bench/RESULTS.md
  // "Pruning the hinge initialisations after 100 coarse epochs").
  int prune_epochs = 0, prune_keep = 9;
  int converge_window = 0;  // > 0: stop when the loss improved < converge_tol (relative)
  double converge_tol = 0;  //      over the last converge_window epochs
  int min_epochs = 0;       // never stop before this many epochs
  // Validation: each target's pair stops on its own losses (the same window, tolerance and
  // minimum), not when the mean over all pairs does. Axis and pivot are held there, so a
  // pair's parameters reach no other pair; a slow pair no longer keeps the converged ones
  // running (fast profile; false: the run stops as a whole).
  bool validation_pair_stop = false;
  // > 0: validation runs its last this many epochs at full resolution, where the errors are
  // measured, and the epochs before on the coarse subsets (coarse_points); 0: all at full.
  int validation_full_epochs = 0;
  // > 0: a fit's kept runs run only their last this many epochs at full resolution, and the
  // epochs between the coarse_epochs and those on the coarse subsets; 0: all after the
  // coarse_epochs at full. Why: most runs reach the epoch cap with the loss still falling,
  // and a full-resolution epoch costs about 16x a coarse one (NN work ~ points^2).
  int full_epochs = 0;
  // The coarse phase after pruning (the fits' with full_epochs, validation's with
  // validation_full_epochs) stops on convergence too, judged on the coarse losses; the full
  // phase then starts its own window. false: the coarse phase runs all its epochs.
  bool coarse_stop = false;

  uint64_t seed = 0;  // point subsets of the coarse phase (Rng split per run)

  // Initial joint value q of every pair. 0 in the reference [C]; with abs'(0) = 0 (G16) the
  // small-motion prior has no gradient at exactly 0, and it is the first Adam step (size lr
  // whatever the gradient) that moves q off 0 there. Tests set it to lr to isolate the prior
  // on targets where reconstruction gives no first step (zero motion fits exactly).
  double value_init = 0;

  // The defaults of §11 for a type and profile.
  static MotionConfig make(MotionType type, MotionProfile profile = MotionProfile::Paper) {
    MotionConfig c;
    c.type = type;
    c.profile = profile;
    if (type == MotionType::kRotation) {
      c.w.small_tau = std::numbers::pi;  // tau_theta = pi [C] (the paper: "a threshold")
      c.w.local = 0.0025;                // rotation_secondary_range_penalty_weight
      c.w.collision = 0.01;              // rotation_collision_penalty_weight
      c.w.detach = 0.01;                 // rotation_mov_base_detach_penalty_weight
      c.w.center_detach = 5.0;           // rotation_mov_center_detach_penalty_weight
      c.epochs = c.validation_epochs = 800;
    } else {
      c.w.small_tau = 1.0;  // tau_d = 1.0 dataset units [C]
      c.w.local = 0.005;    // translation_secondary_range_penalty_weight
      c.w.collision = 0.5;  // translation_collision_penalty_weight
      c.w.detach = 0.5;     // translation_mov_base_detach_penalty_weight
      c.w.center_detach = 0;
      c.terms.center_detach = false;
      c.epochs = c.validation_epochs = 1501;
      c.prealign_option2 = false;  // sliders pre-align with option 1 only
    }
    if (profile == MotionProfile::Fast) {
      c.prealign.window = 50;
      c.prealign.rel_tol = 1e-4;
      c.coarse_points = 256;
      c.coarse_epochs = 200;
      c.keep_inits = 3;
      c.converge_window = 100;
      c.converge_tol = 2e-4;
      c.min_epochs = 300;
      c.validation_pair_stop = true;
      c.validation_full_epochs = 200;
      c.full_epochs = 200;
      c.coarse_stop = true;
    }
    return c;
  }
};

}  // namespace ukmd::pipeline
