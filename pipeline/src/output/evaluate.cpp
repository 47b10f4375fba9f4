// §7 metrics (evaluate.h).
#include "ukmd/pipeline/output/evaluate.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "ukmd/engine/rng.h"

namespace ukmd::pipeline {

namespace {
constexpr double kTwoPi = 2 * std::numbers::pi;

struct PaperRow {
  const char* category;
  PaperFigures f;
};
// METHOD.md §7.1, [S Tab. comparison_basenet / comparison_s2m], "Ours", k = 5.
constexpr PaperRow kPaper[] = {
    {"Box", {0.95, 0.92, 0.02, 5.40, 0.45}},          {"Bucket", {1.0, 1.0, 2.73, 4.76, 0.57}},
    {"Clock", {1.0, 1.0, 5.28, 14.64, 0.22}},         {"Door", {0.86, 0.76, 0.01, 13.92, 0.51}},
    {"Fan", {0.74, 0.69, 13.90, 11.17, 0.09}},        {"Faucet", {0.72, 0.75, 26.96, 15.65, 0.30}},
    {"FoldingChair", {1.0, 1.0, 0.05, 5.83, 0.64}},   {"Knife", {0.92, 0.86, 0.24, 10.73, 0.53}},
    {"Laptop", {0.53, 0.53, 0.02, 2.53, 0.61}},       {"Pliers", {0.7, 0.7, 0.00, 4.92, 0.40}},
    {"Refrigerator", {0.94, 0.90, 0.13, 3.69, 0.62}}, {"Scissors", {0.55, 0.56, 0.52, 4.92, 0.53}},
    {"Stapler", {0.97, 0.95, 1.78, 15.55, 0.60}},     {"StorageFurniture", {0.72, 0.55, 16.34, 9.85, 0.55}},
    {"Table", {0.81, 0.73, 22.90, 15.19, 0.46}},      {"TrashCan", {0.89, 0.83, 6.61, 15.92, 0.47}},
    {"USB", {0.86, 0.72, 10.75, 8.13, 0.21}},         {"Window", {0.98, 0.97, 1.53, 1.95, 0.55}},
    {"Mean", {0.84, 0.80, 6.09, 9.12, 0.46}},
};

}  // namespace

double axis_error_deg(const Vec3d& a, const Vec3d& g) {
  const double d = std::clamp(a.normalized().dot(g.normalized()), -1.0, 1.0);
  const double ang = std::acos(d);
  return (d >= 0 ? ang : std::abs(std::numbers::pi - ang)) * 180.0 / std::numbers::pi;
}

double pivot_error_pct(const Vec3d& p, const Vec3d& c, const Vec3d& g, double diag) {
  const Vec3d gn = g.normalized();
  const Vec3d e = p - c;
  return (e - gn * e.dot(gn)).norm() / diag * 100.0;
}

double range_iou(MotionType type, double lo, double hi, double gt_lo, double gt_hi, double dot, bool* zero_union) {
  if (zero_union) *zero_union = false;
  if (dot < 0) {
    const double l = -hi, h = -lo;
    lo = l, hi = h;
  }
  if (type == MotionType::kRotation) {
    if (lo < -kTwoPi) lo = std::fmod(lo, -kTwoPi);  // Python floor-mod for negative operands
    if (hi > kTwoPi) hi = std::fmod(hi, kTwoPi);
    gt_lo = std::clamp(gt_lo, -kTwoPi, kTwoPi);
    gt_hi = std::clamp(gt_hi, -kTwoPi, kTwoPi);
  }
  const double inter = std::min(hi, gt_hi) - std::max(lo, gt_lo);
  const double uni = std::max(hi, gt_hi) - std::min(lo, gt_lo);
  if (!(uni > 0)) {
    if (zero_union) *zero_union = true;
    return 0.0;
  }
  return std::max(0.0, inter / uni);
}

Metrics evaluate_parts(std::span<const EvalPart> parts, bool with_static, bool rebased) {
  Metrics m;
  double sum_axis = 0, sum_pivot = 0, sum_iou = 0, sum_exact = 0;
  int a5 = 0, a10 = 0, p10 = 0, p25 = 0, right_above = 0, right_below = 0;
  for (const EvalPart& p : parts) {
    if (p.pred != MotionType::kStatic) {
      const bool right = p.pred == p.gt && axis_error_deg(p.axis, p.gt_axis) <= 10;
      ++m.predicted_moving;
      if (p.trust >= kTrustLine) ++m.trusted, right_above += right;
      else right_below += right;
    }
    m.gt_moving += p.gt != MotionType::kStatic;
    m.gt_hinges += p.gt == MotionType::kRotation;
    if (!with_static && p.gt == MotionType::kStatic) continue;
    ++m.parts;
    if (p.pred != p.gt) continue;
    ++m.type_correct;
    if (p.gt == MotionType::kStatic) continue;
    ++m.moving_correct;
    const double dot = std::clamp(p.axis.normalized().dot(p.gt_axis.normalized()), -1.0, 1.0);
    const double ae = axis_error_deg(p.axis, p.gt_axis);
    sum_axis += ae;
    a5 += ae <= 5, a10 += ae <= 10;
    if (p.gt == MotionType::kRotation) {
      ++m.hinge_correct;
      const double pe = pivot_error_pct(p.origin, p.gt_origin, p.gt_axis, p.diag);
      sum_pivot += pe;
      p10 += pe <= 10, p25 += pe <= 25;
    }
    const double s = rebased ? p.pose_offset : 0.0;
    bool zu = false;
    sum_iou += range_iou(p.gt, p.lo, p.hi, p.gt_min - s, p.gt_max - s, dot, &zu);
    m.zero_unions += zu;
    const double exact_lo = p.gt_min - p.pose_offset, exact_hi = p.gt_max - p.pose_offset;
    sum_exact += range_iou(p.gt, exact_lo, exact_hi, p.gt_min - s, p.gt_max - s, 1.0);
  }
  m.type_acc = m.parts ? double(m.type_correct) / m.parts : 0;
  m.axis_deg = m.moving_correct ? sum_axis / m.moving_correct : 0;
  m.range_iou = m.moving_correct ? sum_iou / m.moving_correct : 0;
  m.range_iou_exact = m.moving_correct ? sum_exact / m.moving_correct : 0;
  m.pivot_pct = m.hinge_correct ? sum_pivot / m.hinge_correct : 0;
  if (m.gt_moving) m.axis_within_5 = double(a5) / m.gt_moving, m.axis_within_10 = double(a10) / m.gt_moving;
  if (m.trusted) m.trusted_acc = double(right_above) / m.trusted;
  if (m.predicted_moving > m.trusted) m.untrusted_acc = double(right_below) / (m.predicted_moving - m.trusted);
  if (m.gt_hinges) m.pivot_within_10 = double(p10) / m.gt_hinges, m.pivot_within_25 = double(p25) / m.gt_hinges;
  return m;
}

std::vector<EvalPart> eval_parts(const ShapeResult& shape) {
  std::vector<EvalPart> out;
  for (const PartResult& p : shape.parts) {
    EvalPart e;
    e.shape_id = shape.shape_id;
    e.part = p.filtered_index;
    e.pred = p.type;
    e.axis = p.axis;
    e.origin = p.origin;
    e.lo = p.lo, e.hi = p.hi;
    e.diag = p.part_diag;
    e.pose_offset = p.pose_offset;
    if (p.trust) e.trust = p.trust_value();
    e.gt = p.gt.type;
    e.gt_axis = p.gt.axis;
    e.gt_origin = p.gt.origin;
    e.gt_min = p.gt.lo, e.gt_max = p.gt.hi;
    out.push_back(std::move(e));
  }
  return out;
}

std::vector<std::string> test_split(std::vector<std::string> ids, double train_fraction, uint64_t seed) {
  std::sort(ids.begin(), ids.end());
  Rng rng(seed);
  for (size_t i = ids.size(); i > 1; --i) std::swap(ids[i - 1], ids[rng.below(i)]);  // Fisher-Yates
  const size_t n_train = static_cast<size_t>(std::lround(train_fraction * double(ids.size())));
  std::vector<std::string> test(ids.begin() + std::ptrdiff_t(std::min(n_train, ids.size())), ids.end());
  std::sort(test.begin(), test.end());
  return test;
}

std::optional<PaperFigures> paper_figures(std::string_view category) {
  for (const PaperRow& r : kPaper)
    if (category == r.category) return r.f;
  return std::nullopt;
}

}  // namespace ukmd::pipeline

#include <fstream>
#include <set>
#include <sstream>

namespace ukmd::pipeline {

namespace {
nlohmann::json read_json_file(const std::filesystem::path& p) {
  std::ifstream f(p);
  if (!f) throw std::invalid_argument("[pipeline] cannot read " + p.string());
  try {
    return nlohmann::json::parse(f);
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument("[pipeline] malformed " + p.string() + ": " + e.what());
  }
}

nlohmann::json metrics_row(const std::string& category, const std::string& variant, std::span<const EvalPart> parts,
                           bool rebased, int shapes, double seconds) {
  const Metrics a = evaluate_parts(parts, true, rebased);
  const Metrics b = evaluate_parts(parts, false, rebased);
  nlohmann::json r = {{"category", category},
                      {"variant", variant},
                      {"shapes", shapes},
                      {"parts", a.parts},
                      {"moving_parts", b.parts},
                      {"type_acc", a.type_acc},
                      {"type_acc_no_static", b.type_acc},
                      {"axis_deg", a.axis_deg},
                      {"pivot_pct", a.pivot_pct},
                      {"range_iou", a.range_iou},
                      {"range_iou_exact", a.range_iou_exact},
                      {"axis_within_5", a.axis_within_5},
                      {"axis_within_10", a.axis_within_10},
                      {"pivot_within_10", a.pivot_within_10},
                      {"pivot_within_25", a.pivot_within_25},
                      {"moving_correct", a.moving_correct},
                      {"hinge_correct", a.hinge_correct},
                      {"gt_hinges", a.gt_hinges},
                      {"zero_unions", a.zero_unions},
                      {"seconds", seconds},
                      {"predicted_moving", a.predicted_moving},
                      {"trusted_share", a.predicted_moving ? double(a.trusted) / a.predicted_moving : 0.0},
                      {"trusted_acc", a.trusted_acc},
                      {"untrusted_acc", a.untrusted_acc}};
  if (auto p = paper_figures(category))
    r["paper"] = {{"type_acc", p->type_acc},
                  {"type_acc_no_static", p->type_acc_no_static},
                  {"axis_deg", p->axis_deg},
                  {"pivot_pct", p->pivot_pct},
                  {"range_iou", p->range_iou}};
  return r;
}

constexpr const char* kVariants[] = {"code", "corrected", "test_code", "test_corrected"};
constexpr const char* kPaperFields[] = {"type_acc", "type_acc_no_static", "axis_deg", "pivot_pct", "range_iou"};
constexpr const char* kFields[] = {"type_acc",        "type_acc_no_static", "axis_deg",      "pivot_pct",
                                   "range_iou",       "range_iou_exact",    "axis_within_5", "axis_within_10",
                                   "pivot_within_10", "pivot_within_25",    "trusted_share", "trusted_acc",
                                   "untrusted_acc"};

// A sweep folder (ukmd-run over a folder of categories) stands for its category runs.
std::vector<std::filesystem::path> expand_sweeps(std::span<const std::filesystem::path> outs) {
  std::vector<std::filesystem::path> r;
  for (const auto& o : outs) {
    if (std::filesystem::exists(o / "run.json") || !std::filesystem::exists(o / "sweep.json")) {
      r.push_back(o);
      continue;
    }
    const nlohmann::json sw = read_json_file(o / "sweep.json");
    try {
      for (const auto& c : sw.at("categories"))
        if (c.value("completed", false)) r.push_back(o / c.at("out").get<std::string>());
    } catch (const nlohmann::json::exception& e) {
      throw std::invalid_argument("[pipeline] malformed " + (o / "sweep.json").string() + ": " + e.what());
    }
  }
  return r;
}
}  // namespace

nlohmann::json evaluate_runs(std::span<const std::filesystem::path> outs_given) {
  nlohmann::json rows = nlohmann::json::array();
  const std::vector<std::filesystem::path> outs = expand_sweeps(outs_given);
  for (const auto& out : outs) {
    const nlohmann::json run = read_json_file(out / "run.json");
    const double seconds = run.value("timing_total_seconds", 0.0);
    const std::string category = run.value("category", std::string("?"));
    const double frac = run.at("config").at("split").at("train_fraction").get<double>();
    const uint64_t seed = run.at("config").at("split").at("seed").get<uint64_t>();
    std::vector<EvalPart> all;
    std::vector<std::string> ids;
    std::vector<std::filesystem::path> files;
    for (const auto& e : std::filesystem::directory_iterator(out / "shapes"))
      if (e.path().extension() == ".json") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    // Every shape the run wrote, or no figures: a missing file would silently drop its parts.
    const int counted = run.contains("counts") ? run["counts"].value("shapes", -1) : -1;
    if (counted >= 0 && counted != int(files.size()))
      throw InputError("[pipeline] " + (out / "run.json").string() + " counts " + std::to_string(counted) +
                       " shapes, " + (out / "shapes").string() + " holds " + std::to_string(files.size()));
    for (const auto& f : files) {
      const ShapeResult shape = parse_shape_result(read_text_file(f), f.string());
      if (!shape.parts.empty()) ids.push_back(shape.shape_id);
      for (EvalPart& p : eval_parts(shape)) all.push_back(std::move(p));
    }
    const std::vector<std::string> test_ids = test_split(ids, frac, seed);
    const std::set<std::string> test(test_ids.begin(), test_ids.end());
    std::vector<EvalPart> tparts;
    for (const EvalPart& p : all)
      if (test.count(p.shape_id)) tparts.push_back(p);
    rows.push_back(metrics_row(category, "code", all, false, int(ids.size()), seconds));
    rows.push_back(metrics_row(category, "corrected", all, true, int(ids.size()), seconds));
    rows.push_back(metrics_row(category, "test_code", tparts, false, int(test.size()), seconds));
    rows.push_back(metrics_row(category, "test_corrected", tparts, true, int(test.size()), seconds));
  }
  // Mean over folders per variant (and the paper's mean row beside it).
  const auto paper_mean = paper_figures("Mean");
  for (const char* v : kVariants) {
    nlohmann::json m = {{"category", "Mean"}, {"variant", v}, {"runs", 0}, {"seconds", 0.0}};
    for (const char* f : kFields) m[f] = 0.0;
    int n = 0;
    for (const auto& r : rows)
      if (r["variant"] == v && r["category"] != "Mean") {
        ++n;
        for (const char* f : kFields) m[f] = m[f].get<double>() + r[f].get<double>();
        m["seconds"] = m["seconds"].get<double>() + r["seconds"].get<double>();  // the sum, not a mean
      }
    if (n == 0) continue;
    for (const char* f : kFields) m[f] = m[f].get<double>() / n;
    m["runs"] = n;
    m["paper"] = {{"type_acc", paper_mean->type_acc},
                  {"type_acc_no_static", paper_mean->type_acc_no_static},
                  {"axis_deg", paper_mean->axis_deg},
                  {"pivot_pct", paper_mean->pivot_pct},
                  {"range_iou", paper_mean->range_iou}};
    rows.push_back(m);
  }
  return {{"rows", rows}};
}

std::string evaluation_markdown(const nlohmann::json& report) {
  std::ostringstream s;
  s << "| category | variant | shapes | time (min) | TypeAcc | w/o static | Axis° | Pivot % | IoU | IoU exact |"
       " Axis ≤5° | ≤10° | Pivot ≤10 % | ≤25 % | trusted share / right / others right |"
       " paper TypeAcc / w/o static / Axis° / Pivot % / IoU |\n";
  s << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  char buf[512];
  for (const auto& r : report.at("rows")) {
    std::snprintf(buf, sizeof buf,
                  "| %s | %s | %d | %.1f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f |",
                  r["category"].get<std::string>().c_str(), r["variant"].get<std::string>().c_str(),
                  r.value("shapes", r.value("runs", 0)), r.value("seconds", 0.0) / 60.0, r["type_acc"].get<double>(),
                  r["type_acc_no_static"].get<double>(), r["axis_deg"].get<double>(), r["pivot_pct"].get<double>(),
                  r["range_iou"].get<double>(), r["range_iou_exact"].get<double>(), r["axis_within_5"].get<double>(),
                  r["axis_within_10"].get<double>(), r["pivot_within_10"].get<double>(),
                  r["pivot_within_25"].get<double>());
    s << buf;
    std::snprintf(buf, sizeof buf, " %.2f / %.2f / %.2f |", r["trusted_share"].get<double>(),
                  r["trusted_acc"].get<double>(), r["untrusted_acc"].get<double>());
    s << buf;
    if (r.contains("paper")) {
      const auto& p = r["paper"];
      std::snprintf(buf, sizeof buf, " %.2f / %.2f / %.2f / %.2f / %.2f |\n", p["type_acc"].get<double>(),
                    p["type_acc_no_static"].get<double>(), p["axis_deg"].get<double>(), p["pivot_pct"].get<double>(),
                    p["range_iou"].get<double>());
      s << buf;
    } else {
      s << " - |\n";
    }
  }
  return s.str();
}

std::string evaluation_csv(const nlohmann::json& report) {
  std::ostringstream s;
  s << "category,variant,shapes,seconds";
  for (const char* f : kFields) s << ',' << f;
  for (const char* f : kPaperFields) s << ",paper_" << f;
  s << '\n';
  for (const auto& r : report.at("rows")) {
    s << r["category"].get<std::string>() << ',' << r["variant"].get<std::string>() << ','
      << r.value("shapes", r.value("runs", 0)) << ',' << r.value("seconds", 0.0);
    for (const char* f : kFields) s << ',' << r[f].get<double>();
    for (const char* f : kPaperFields) {
      s << ',';
      if (r.contains("paper")) s << r["paper"][f].get<double>();
    }
    s << '\n';
  }
  return s.str();
}

}  // namespace ukmd::pipeline
