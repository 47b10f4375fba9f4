// Evaluation (METHOD.md §7, [C accuracy.py]) of a run's per-part predictions against the
// ground truth kept beside them (ukmd-run's shapes/<id>.json, all in the shape frame).
//   type accuracy   pred type == GT type over the parts evaluated; without static, GT-static
//                   parts are skipped (a GT-moving part predicted static still counts wrong)
//   axis error      acos(|a . g|) in degrees (sign folded), correctly typed moving parts
//   pivot error     distance from the predicted pivot to the GT axis line, % of the part's AABB
//                   diagonal; correctly typed hinges only
//   range IoU       mirrored to [-hi, -lo] when a . g < 0; hinges: lo < -2pi -> lo mod -2pi,
//                   hi > 2pi -> hi mod 2pi, GT clipped to [-2pi, 2pi]; IoU clipped at 0; a zero
//                   union counts as 0 and is counted (G31)
//   IoU exact       the range IoU the exact answer would score over the same parts: the GT range
//                   from the shape's own pose, [min - s, max - s], scored like a prediction.
//                   1 rebased (below 1 only where a hinge's range passes 2 pi: the prediction
//                   wraps, the GT clips); under `parity` below 1, since a range exact for the
//                   pose the shape is in loses the overlap s shifts away (a range given from
//                   the unmoved rest pose would score 1 there, and be wrong for the shape)
//   thresholds      (beyond §7, as the articulation literature reports them) the share of
//                   GT-moving parts whose type is right and whose axis error is <= 5 / 10
//                   degrees, and of GT hinges typed hinge with pivot error <= 10 / 25 %; a
//                   mean hides what these show (one 90-degree drawer against ten exact ones)
//   trust           over the parts predicted moving: the share with trust >= kTrustLine (the
//                   run's own per-part score, resolve.h joint_trust) and how often those, and
//                   the rest, are right (type right and axis within 10 degrees)
// Two GT conventions (G4): `parity` uses the GT range as the released code keeps it (relative
// to the unperturbed rest pose), `rebased` shifts it by the pose offset s ([min - s, max - s]).
// Two evaluation sets (G6): all shapes ([C]) or the test 40 % of a seeded 60/40 shape split.
#pragma once

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "ukmd/engine/types.h"
#include "ukmd/pipeline/load/mobility.h"
#include "ukmd/pipeline/output/shape_result.h"

namespace ukmd::pipeline {

struct EvalPart {
  std::string shape_id;
  int32_t part = -1;  // filtered index
  MotionType pred = MotionType::kStatic;
  Vec3d axis = Vec3d::UnitY(), origin = Vec3d::Zero();
  double lo = 0, hi = 0;  // predicted range, relative to the current pose
  MotionType gt = MotionType::kStatic;
  Vec3d gt_axis = Vec3d::UnitY(), gt_origin = Vec3d::Zero();
  double gt_min = 0, gt_max = 0;  // as the released code keeps it (unrebased)
  double pose_offset = 0;         // s
  double diag = 1;                // AABB diagonal of the part's own mesh samples
  double trust = -1;              // the run's trust score (-1: not recorded)
};

inline constexpr double kTrustLine = 0.5;

struct Metrics {
  int parts = 0;  // evaluated for type accuracy
  int type_correct = 0;
  int moving_correct = 0;  // correctly typed moving parts (axis, IoU averages)
  int hinge_correct = 0;   // correctly typed hinges (pivot average)
  int zero_unions = 0;
  double type_acc = 0, axis_deg = 0, pivot_pct = 0, range_iou = 0;  // NaN-free: 0 when empty
  double range_iou_exact = 0;                                       // the exact range's IoU, same parts
  int gt_moving = 0, gt_hinges = 0;                                 // threshold denominators (static parts never count)
  double axis_within_5 = 0, axis_within_10 = 0, pivot_within_10 = 0, pivot_within_25 = 0;
  int predicted_moving = 0, trusted = 0;      // predicted moving; of those, trust >= kTrustLine
  double trusted_acc = 0, untrusted_acc = 0;  // right (type, axis <= 10 deg) above / below the line
};

double axis_error_deg(const Vec3d& a, const Vec3d& g);
double pivot_error_pct(const Vec3d& p, const Vec3d& c, const Vec3d& g, double diag);
// §7 range IoU; `dot` = a . g decides the mirroring. zero_union (optional) is set for 0/0.
double range_iou(MotionType type, double lo, double hi, double gt_lo, double gt_hi, double dot,
                 bool* zero_union = nullptr);

Metrics evaluate_parts(std::span<const EvalPart> parts, bool with_static, bool rebased);

// The parts of one shape's result.
std::vector<EvalPart> eval_parts(const ShapeResult& shape);

// The test shapes (1 - train_fraction) of a seeded split over `ids` (sorted first): the train
// set is the first round(train_fraction n) of a seeded permutation (§1.8).
std::vector<std::string> test_split(std::vector<std::string> ids, double train_fraction, uint64_t seed);

// The paper's per-category "Ours" figures (§7.1): type acc, type acc w/o static, axis deg,
// centre %, range IoU. `category` is a model_cat name (e.g. "StorageFurniture"); "Mean" gives
// the mean row.
struct PaperFigures {
  double type_acc, type_acc_no_static, axis_deg, pivot_pct, range_iou;
};
std::optional<PaperFigures> paper_figures(std::string_view category);

}  // namespace ukmd::pipeline

#include <filesystem>

namespace ukmd::pipeline {

// Evaluates ukmd-run output folders (shapes/*.json, run.json for the category and the split):
// per folder four variants, "code" (all shapes, GT range as kept: the released accuracy.py),
// "corrected" (all shapes, GT rebased by the pose offset), "test_code" and "test_corrected" (the
// test 40 % of the seeded split); then the mean over folders per variant. Each row holds both
// type accuracies, axis, pivot, IoU, counts, and the paper's figures for the category.
nlohmann::json evaluate_runs(std::span<const std::filesystem::path> outs);
std::string evaluation_markdown(const nlohmann::json& report);
std::string evaluation_csv(const nlohmann::json& report);

}  // namespace ukmd::pipeline
