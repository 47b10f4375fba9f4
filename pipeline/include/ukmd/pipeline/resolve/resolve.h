// Resolution (METHOD.md §6.2 - §6.5, [C resolve.py]): from every iteration's annotation and
// validation of each joint, pick one potential motion per type, choose the joint's type by
// confidence, then decide per part of a shape whether it moves at all.
//   §6.2  per type: the iteration it* >= first_iteration with the smallest group error E_g [C]
//         or validation score (ResolveConfig); its validation gives range and confidence.
//   §6.4  rotation if C_rot >= C_trans (rotation wins ties, 0 = 0 included), optionally with
//         confidences recounted at a stricter valid error; C* = max(C_rot, C_trans).
//   §6.5  per part j: C_mov = k3 mean(M_mov) + k4 |M_mov| over the C* of the joints whose moving
//         group holds j, C_base = k3 mean(M_base) + k5 |M_base| over the joints whose base is j
//         (empty: 1e-13); static when C_base sigma_j > C_mov (sigma_j the mean OBB half-extent of
//         part j), each side first weighted by ground contact (ResolveConfig::root_static_weight,
//         for the roots that carry the shape: support_footprint); then the overrides (largest
//         movable -> moving, largest static -> static, last maximum on ties; of two parts the
//         one the shape stands on, two_part_root_static; then the forced-static part, G7).
// Part indices are the shape's filtered part ids (0..n-1); joint k of a shape is part k's joint.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "ukmd/engine/types.h"
#include "ukmd/pipeline/load/mobility.h"
#include "ukmd/pipeline/motion/motion_config.h"
#include "ukmd/pipeline/motion/motion_range.h"

namespace ukmd::pipeline {

// §6.4: how a joint's type is chosen from its two validations (rotation wins every tie).
enum class TypeChoice : uint8_t {
  kConfidence,           // [C] C_rot >= C_trans at valid_error (50): both saturate there, so the
                         // finer bins decide (Knife's sliding blades came out hinges)
  kStrictConfidence,     // the confidences recounted at type_valid_error; [C]'s rule when both 0
  kStrictCount,          // the counts of validation errors below type_valid_error (no bins)
  kBestQuarter,          // the mean of the best quarter of each type's validation errors
  kBestQuarterAdjusted,  // the same, less each type's small-motion prior (resolve.h)
};

// G7 forced-static override (§6.5).
enum class ForcedStatic : uint8_t {
  kPartZero,     // [C] largest_as_static labels filtered part index 0 (the index never updates)
  kLargestArea,  // [P] corrected: the part with the largest mesh surface area
  kNone,
};

// §6.2: how resolve ranks one type's iterations for a joint.
enum class IterationChoice : uint8_t {
  kGroupLoss,       // [C] the smallest E_g of the annotation fit
  kValidationHalf,  // the smallest mean of the better half of the validation errors
};

// §6.2 - §6.5. These act only after the last checkpoint, so `--resume` may change them.
struct ResolveConfig {
  // §6.2 deviations, measured on the same fits of 10 categories (bench/RESULTS.md "Resolve deviations"): E_g is
  // not comparable across iterations (each fit has its own 5 targets), while every
  // iteration's validation covers the same 16 cluster members; and the embedding-sampled
  // targets of it >= 1 were often worse than it = 0's nearest ones (fast profile).
  // Mean axis error 14.1 -> 11.0 degrees, pivot 10.9 -> 9.8 %. Parity: kGroupLoss, 1.
  IterationChoice iteration_choice = IterationChoice::kValidationHalf;
  int first_iteration = 0;                     // it* among it >= this; [C resolve.py] 1
  RangeConfig range;                           // valid error 50, lambda1 = 2, lambda2 = 1, N_bin > 2 [C]
  double k3 = 1, k4_moving = 3, k5_base = 10;  // lambda3, lambda4 (moving / base) [C]
  bool force_most_movable = true;              // override 1 [C]
  bool force_most_static = true;               // override 2 [C]
  // Override 2 only in a shape that keeps a part on the ground (a supporting root, §1.4).
  // Why: it holds one part still because an object stands on a part that does not move;
  // where the part it stands on was not kept (dropped by the part filter, so no kept part
  // reaches the floor), every kept part may move relative to it: Faucet switches whose body
  // was dropped, both hinges in the ground truth, one of them forced static. false: [C].
  bool force_static_needs_root = true;
  // Ground contact: a part that touches the bottom of the shape (§1.4 root) has its static
  // score, and a part that does not its movable score, multiplied by this before the static
  // test and the overrides. Why: an object stands on the part that does not move, and the
  // confidences of a two-part shape's two joints describe the same relative motion, so
  // without it the larger part is called static (Knife blades, Faucet frames). 1: [C].
  double root_static_weight = 2;
  // Which roots carry the object: a root counts for root_static_weight only when its ground
  // footprint (§1.4) is at least this share of the largest root footprint in its shape. Why:
  // a door, a lid or a screen posed down to the floor touches it along an edge, while the
  // object stands on the part whose footprint spans its base; counted as roots both, the
  // confidences alone decided (StorageFurniture doors static beside their carcass, a Laptop
  // screen beside its keyboard). 0: every root counts (the rule before).
  double support_footprint = 0.3;
  // In a shape of two kept parts of which exactly one carries it (a supporting root, above),
  // that one is static and the other moves, after overrides 1 and 2 and before the
  // forced-static part. Why: the two joints are one relative motion seen from either side, so
  // their fits cannot say which part moves (each is compared with its own kind in other
  // shapes: a faucet frame "turns" onto other faucets' frames), and an object stands on the
  // part that does not move. false: [C].
  bool two_part_root_static = true;
  // override 3, G7. Default none, not parity: overrides 1 and 2 already leave every shape one
  // moving and one static part, and a third one contradicts them where the moving part is
  // the first listed or the larger. Same fits, type accuracy without static parts: Knife
  // 0.00 part_zero (every blade forced static), 0.38 largest_area, 0.38 none; synthetic
  // laptops 1.00 part_zero, 0.00 largest_area (the lid with its screen has more area), 1.00 none.
  ForcedStatic forced_static = ForcedStatic::kNone;
  int sigma_samples = 1000;  // samples of part j for sigma_j and the eval diagonal (G32)
  // §6.4 type choice (TypeChoice); type_valid_error is the stricter valid error of the
  // kStrict* rules. bench/RESULTS.md "Resolve deviations" has the measurements behind the default.
  TypeChoice type_choice = TypeChoice::kBestQuarterAdjusted;
  double type_valid_error = 10;
  // >= 0: kBestQuarterAdjusted (and trust's margin and fit) also price each target's local
  // translation |l_t| (§4.3) at this one weight for both types, instead of each fit's own
  // (MotionWeights::local: hinge 0.0025, slider 0.005). Why: a hinge's l moves its part in
  // every direction and a slider's only off its axis, so the types differ on a target mostly
  // by how much l each needs; where targets sit in other positions in their shapes (drawers
  // of other cabinets) both need the same l, and the slider paid twice the hinge's price for
  // it, which typed drawers as hinges. 0.0025: the hinge's own weight. < 0: as fitted ([C]).
  double type_local_weight = 0.0025;
  // A hinge part rotationally symmetric about one box axis (symmetry.h: a knob, a turntable)
  // gets that axis through its box centre: turning about it changes no geometry, so the fit's
  // own axis is arbitrary there (Microwave turntables came out 60-90 degrees off). A round lid
  // hinged at its rim would be mislabelled. Not in the paper or the code ([C]: false).
  bool symmetric_hinge_axis = true;
  // A hinge given its symmetry axis (above) turns freely: range [-2pi, 2pi], how a joint
  // without limits is stored (mobility.h), exported as a continuous joint. Why: turning the
  // part changes no geometry, so its targets cannot show a range (their valid values sit at
  // quarter turns of its box); every such part of the shared categories (turntables, a dial)
  // turns without limit. Not in the paper or the code ([C]: false).
  bool symmetric_full_turn = true;
  // With symmetric_hinge_axis: a hinge part symmetric only under turns of 2 pi / n about one
  // box axis (symmetry.h nfold_symmetry_axis: spoked handwheels, fan blades) is treated as
  // symmetric about it too: that axis through its box centre, and a free turn with
  // symmetric_full_turn. Its fits see no more hinge than a round knob's (Safe handwheels came
  // out 90 degrees off, with 1-2 valid targets). Not in the paper or the code ([C]: false).
  bool nfold_symmetric_axis = true;
  // > 0: a hinge not given its symmetry axis keeps its fitted axis but passes through the
  // centroid of its part's contact points with the base (§2.6), when those lie within this
  // share of the moving box's diagonal of the line through it along the axis (RMS distance;
  // contact_pivot.h). Why: the local translation l lets a fit turn about any parallel line and
  // translate back, so the fitted pivot is loosely held (the re-centring of §4.8 helps, but
  // Faucet switches with no valid target kept pivots 30-70 % of the diagonal off), while a posed
  // part touches its base where it is hinged. Contacts spread across the axis (a handle
  // resting on a rim, a lid on its box) say less, so those keep the fit's pivot. 0: off
  // (the paper and [C]).
  double contact_pivot_spread = 0.15;
  // > 0: a hinge not given its symmetry axis whose part's contact points form a line (their
  // elongation, contact_pivot.h contact_line, at least this) that its fitted axis crosses at
  // more than 60 degrees takes the moving box's axis nearest to that line (then the contact
  // pivot above). Why: turning about an axis across the line the part touches its base along
  // drives the part through the base; the fits do so where a door posed as a flap lands on
  // other cabinets' doors turned a quarter turn about its long box axis (the box-turn fits of
  // box_turn_tolerance, when every iteration is one). On the shared categories no hinge whose
  // fitted axis was right has contacts that long across it (at most 4.1, a Bucket handle;
  // the doors it sets right 7.2-15.5). 0: off (the paper and [C]).
  double contact_axis_elongation = 6;
  // > 0: a reported axis (either type) within this many degrees of one of the shape's frame
  // axes (up, and the two horizontal axes turned by the shape's up rotation, §1.5) takes that
  // axis, its sense kept. Why: the box axes that §4.9 snaps to are estimated from samples and
  // tilt by their noise (Laptop screens whose hinge lies exactly along a frame axis came out
  // 0.005-0.27 degrees off, a Box lid 0.43), while the dataset's objects stand in their frame,
  // and the tilts of real joints seen there are mostly larger (Bucket handles 0.3-6.3 degrees,
  // a Laptop 1.0). 0: off (the paper and [C]).
  double frame_axis_degrees = 0.5;
  // > 0: a slider's reported direction within this many degrees of an axis of its moving
  // part's Y-aligned box takes that axis, its sense kept (before the frame axis above). Why:
  // with motion.slider_ybox_axes the fit also holds the minimum-volume box's axes, which a
  // handle, an open top or a taper pitches by up to 9.2 degrees off the upright box's (on the
  // shared data's sliders that run along an upright-box axis); the pitched axis can win the
  // fit by absorbing how the targets' parts sit (a blade and three drawers, 2.3-6 degrees
  // off), and holding it out of the fit changes the fit's evidence instead (a blade then
  // typed hinge, motion.slider_distinct_degrees). A part that slides at a pitch of its own (a
  // faucet's 24 degrees) lies beyond the tolerance. 0: off (the paper and [C]).
  double slider_upright_degrees = 10;
  // > 0: after the type rule, a slider that would carry a flat part off its own face is a hinge
  // when the hinge has a valid target (slides_off_face below: the moving box's axis nearest
  // its direction is the box's thinnest, at most this share of the middle extent, and the
  // range longer than the part is thick). Why: a flat part is held along its edges, so it
  // slides in its plane (drawers, trays, blades, sliding panels) and along its normal only as
  // a button does, by less than its thickness; a door posed open lands on other cabinets'
  // closed doors by a slide along its normal as well as by a turn, and the type rule's
  // evidence then nearly ties (doors of the shared categories; no ground-truth slider there
  // moves that way). A hinge with no valid target has an arbitrary axis, so the slider
  // stays. 0: off (the paper and [C]).
  double flat_slider_ratio = 0.5;
  // With symmetric_hinge_axis: after the type rule, a slider whose part is symmetric about one
  // box axis (symmetry.h, n-fold too with nfold_symmetric_axis) and whose direction is nearest
  // another box axis is a hinge about its symmetry axis, when the hinge explains a target. Why:
  // turning such a part changes no geometry, so its hinge fit reaches other parts of its kind
  // only through the local translation l, as a sideways slide does, and the two types' evidence
  // ties (a microwave turntable typed slider by a margin of 0.001); a body of revolution turns
  // (knobs, turntables, wheels) or slides along its axis (buttons, plungers, caps). false: off
  // (the paper and [C]).
  bool symmetric_slider_turns = true;
  // The error scale of trust's fit factor, exp(-q / scale) (resolve.h joint_trust). 40: on
  // the shared categories 43 % of the moving answers are then above the trust line, 94 % of
  // them right, against 64 % of the rest (20: 23 % above, 98 % right).
  double trust_fit_scale = 40;
  // > 0: after the type rule, a type whose motion over its own fitted range carries at least
  // this share more of the part through the rest of its shape than the other type's does is
  // replaced by the other (clearance.h range_blocked_fraction). Why: a drawer's hinge fit can
  // reconstruct its targets by turning it 90 degrees through its carcass. 0: off ([C]).
  double type_blocked_margin = 0;
  // > 0: the hinge reported (axis, pivot, range) comes from the best iteration whose
  // validation values are not box turns (motion_range.h box_turns, this tolerance in
  // radians), when there is one; the type and the static decision still weigh the best
  // iteration, whose targets a turn explains either way. Why: a wrong axis can match targets
  // that turn about another edge by a quarter turn of the part's box (StorageFurniture flaps
  // posed open, fitted about their own long box axis, every turning value at +-pi/2). 0: off
  // ([C]).
  double box_turn_tolerance = 0.1;
  // > 0: each end of the chosen type's range is cut back to where its motion from the pose
  // would carry more than this share of the part's samples through the rest of its shape
  // (clearance.h free_range_end; not for a part given its symmetry axis). Why: the range
  // spans the values that explain other shapes' parts, and those reach past where this
  // part stops: a screen or lid closing onto its base, a blade into its handle's end, a
  // bucket handle through its bucket. The share, not the first sample: a posed part's mesh
  // often overlaps its base a little, and its rim brushes the frame it closes against. 0: off
  // (the paper and [C]).
  double range_clearance = 0.2;
};

// One joint's annotation and validation for one type in one iteration.
struct TypeAnnotation {
  int iteration = -1;
  double group_loss = 0;              // E_g of the annotation fit
  Vec3f axis = Vec3f::UnitY();        // snapped axis
  Vec3f pivot = Vec3f::Zero();        // hinge pivot; slider: the moving OBB centre (unused, G34)
  std::vector<int32_t> group;         // [source, targets...] global joint indices of the fit
  std::vector<float> values;          // validation q_st per cluster member
  std::vector<float> errors;          // validation 1000 L_st
  std::vector<float> local;           // validation |l_t| (MotionValidation::local); empty in
                                      // checkpoints written before it was recorded
  std::vector<float> reconstruction;  // validation 1000 L_rec (MotionValidation); empty in
                                      // checkpoints written before it was recorded
  MotionRange range;                  // §6.3 from the validation
};

// §6.2: the annotation of `per_iteration` (index = iteration) with the best score among
// iterations >= first (when none is that late, among all; strict <, so the earliest wins
// ties). Score: E_g ([C], kGroupLoss) or the mean of the better half (ceil(n/2)) of the
// validation errors (kValidationHalf; E_g when there are none). `passed_over` (may be empty)
// marks iterations that count only when every candidate is marked. Empty input throws.
const TypeAnnotation& choose_iteration(std::span<const TypeAnnotation> per_iteration, int first,
                                       IterationChoice how = IterationChoice::kGroupLoss,
                                       const std::vector<bool>& passed_over = {});

// What a comparison between the types takes out of a type's validation errors, in error
// units. The small-motion prior 1000 weight relu(tau - |q|) (MotionWeights::small, small_tau):
// every near-rest target pays it, a hinge up to 3.1 and a slider up to 1. `local`
// (ResolveConfig::type_local_weight): a further 1000 local |l_t| per target, the part of the
// fit's local-translation penalty above the price both types share (0: none).
struct TypePrior {
  double weight = 0.001, tau = 0;  // err units: 1000 weight relu(tau - |q|) (MotionWeights)
  double local = 0;                // err units: 1000 local |l_t| (an empty `local` adds none)
};

// A type's prior from its fit's weights `w`: the small-motion term, and the local-translation
// weight above `type_local_weight` (ResolveConfig; < 0: none, each fit's own price).
TypePrior type_prior(const MotionWeights& w, double type_local_weight);

struct JointDecision {
  MotionType type = MotionType::kRotation;  // kRotation or kTranslation (§6.4)
  double confidence = 0;                    // C* = max(C_rot, C_trans)
  const TypeAnnotation* rotation = nullptr;
  const TypeAnnotation* translation = nullptr;
  const TypeAnnotation& chosen() const { return type == MotionType::kRotation ? *rotation : *translation; }
};

// §6.4 by cfg.type_choice (TypeChoice above; rotation wins ties). The priors serve
// kBestQuarterAdjusted. `confidence` is always C* = max(C_rot, C_trans) of the range
// confidences (§6.4), which §6.5 uses.
JointDecision choose_type(const TypeAnnotation& rotation, const TypeAnnotation& translation,
                          const ResolveConfig& cfg = {}, const TypePrior& rotation_prior = {},
                          const TypePrior& translation_prior = {});

// §6.2 - §6.4 for one joint from its annotations per iteration (index = iteration) of each
// type: the type by choose_type from each type's choose_iteration, then, with
// cfg.box_turn_tolerance > 0, the hinge reported (`rotation`) from the best iteration whose
// validation values are not box turns (motion_range.h box_turns), when there is one. The
// decision points into the spans.
JointDecision choose_joint(std::span<const TypeAnnotation> rotation_iterations,
                           std::span<const TypeAnnotation> translation_iterations, const ResolveConfig& cfg,
                           const TypePrior& rotation_prior, const TypePrior& translation_prior);

// The other type when the chosen one's blocked share (clearance.h range_blocked_fraction, in
// [0, 1]) exceeds the other's by at least `margin` (> 0); `d` unchanged otherwise. Returns
// whether it switched.
bool prefer_unblocked(JointDecision& d, double blocked_rotation, double blocked_translation, double margin);

// The mean of the best quarter (at least one) of a validation's errors, each less its
// small-motion prior 1000 weight relu(tau - |q|) (tau 0: the raw errors) and 1000 local |l_t|;
// E_g (x 1000) when there is no validation.
double best_quarter(const TypeAnnotation& a, const TypePrior& prior);

// Trust: how far a user can believe one joint's answer, in [0, 1], from what the run saw
// without labels. Three factors, each in [0, 1], multiplied:
//   agreement  the share of iterations whose fit of the chosen type has its axis within 10
//              degrees of the chosen axis and, for a hinge, is not a box-turn fit
//              (ResolveConfig::box_turn_tolerance; 1 when the symmetric-part rule set the
//              axis): an answer that other targets reproduce by turning, not by box symmetry
//   margin     how clearly the two types differ: |ln(q_rot / q_trans)| / ln 2, clipped to 1,
//              q = best_quarter with the type's prior: the mean of the best quarter of its
//              validation errors less its small-motion prior (the type-specific term every
//              near-rest target pays) and the local-translation term of type_local_weight
//   fit        exp(-q_chosen / cfg.trust_fit_scale): how well the chosen type explains its best
//              cluster members
// value = agreement (0.5 + 0.5 margin) fit. Measured on the shared categories
// (bench/RESULTS.md "Trust"): parts above 0.5 are right far more often than those below.
struct JointTrust {
  double agreement = 0, margin = 0, fit = 0, value = 0;
};
JointTrust joint_trust(std::span<const TypeAnnotation> rotation_iterations,
                       std::span<const TypeAnnotation> translation_iterations, const JointDecision& d,
                       bool symmetry_axis, const TypePrior& rotation_prior, const TypePrior& translation_prior,
                       const ResolveConfig& cfg = {});

struct PartStaticInput {
  std::vector<int32_t> moving_group;  // the part's joint: mov_part_indices (its own id first)
  int32_t base = -1;                  // the part's joint: base part id
  double joint_confidence = 0;        // C* of the part's joint
  double sigma = 1;                   // mean OBB half-extent of the part
  double area = 0;                    // mesh surface area (ForcedStatic::kLargestArea)
  bool root = false;                  // carries the shape: a supporting root (root_static_weight)
};

struct PartStaticDecision {
  bool is_static = false;
  double c_mov = 0, c_base = 0;
  double movable = 0, static_score = 0;  // (C_mov / C_base) / sigma, (C_base / C_mov) sigma
};

// Per part of one shape (index = part id): a root whose ground footprint is at least `share` of
// the largest root footprint of the shape (ResolveConfig::support_footprint); with share 0, or
// where no root has a footprint, every root. `root` and `footprint` have one entry per part.
std::vector<bool> supporting_roots(const std::vector<bool>& root, std::span<const double> footprint, double share);

// `axis` (unit) replaced by the nearest of the frame axes Y, R_y(up_rotation) X and
// R_y(up_rotation) Z, with the sign of their dot product, when it lies within `max_degrees` of
// it (ResolveConfig::frame_axis_degrees); otherwise `axis` unchanged.
Vec3f frame_axis(const Vec3f& axis, double up_rotation, double max_degrees);

// `axis` (unit) replaced by the one of `axes` (unit, pairwise orthogonal) that lies within
// `max_degrees` (< 45) of it, with the sign of their dot product; otherwise (or when
// max_degrees <= 0) `axis` unchanged. frame_axis is this over the shape's frame axes,
// ResolveConfig::slider_upright_degrees over the moving part's Y-aligned box axes.
Vec3f nearest_axis_within(const Vec3f& axis, std::span<const Vec3d> axes, double max_degrees);

// Why a slider the type rule chose is a hinge instead (ResolveConfig::flat_slider_ratio,
// symmetric_slider_turns), or kNone. `d` the type rule's decision (its translation's axis and
// range, its rotation's confidence), `box` the moving part's minimum-volume box, `symmetry_axis`
// its symmetry axis (symmetry.h; -1 for none). Either needs d.type kTranslation and the hinge to
// explain a target (its range confidence > 0): without one the hinge's axis is arbitrary.
enum class SliderTurn { kNone, kOffFace, kSideways };
SliderTurn slider_turn(const JointDecision& d, const Box& box, int symmetry_axis, const ResolveConfig& cfg);

// ResolveConfig::flat_slider_ratio (> 0): whether a slide along `axis` (any length) over
// [lo, hi] carries the part of `box` (its minimum-volume box) off its own face: the box axis
// nearest `axis` is the one of the smallest half-extent, that half-extent is at most `ratio`
// times the middle one, and hi - lo exceeds the part's thickness (twice that half-extent).
bool slides_off_face(const Vec3f& axis, double lo, double hi, const Box& box, double ratio);

// ResolveConfig::slider_upright_degrees: nearest_axis_within over the axes of `ybox`, the
// Y-aligned box of the part's moving cloud (MotionJoint::moving_ybox, whose axes the fits hold).
Vec3f upright_box_axis(const Vec3f& axis, const Box& ybox, double max_degrees);

// §6.5 over the parts of one shape (index = part id).
std::vector<PartStaticDecision> decide_static(std::span<const PartStaticInput> parts, const ResolveConfig& cfg);

}  // namespace ukmd::pipeline
