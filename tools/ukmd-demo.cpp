// ukmd-demo: the engine end to end on an embedded default, with no outside data.
// Generates a seeded synthetic category in the PartNet-Mobility layout (or, with --input,
// reads a real category folder), loads it (joints, clouds, boxes, contacts), then fits each
// movable joint's motion to k other joints of the same ground-truth type (the next in
// loading order, or the nearest by the §3 rigid joint alignment) with the motion
// optimisation (pre-alignment, all initialisations, priors, snapping), and prints what it
// found beside the ground truth.
// Types are taken from the ground truth here: this demo shows the fitting machinery; the
// unsupervised type and static decisions belong to ukmd-run.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "ukmd/engine/parallel.h"
#include "ukmd/pipeline/motion/clearance.h"
#include "ukmd/pipeline/load/dataset.h"
#include "ukmd/pipeline/grouping/grouping.h"
#include "ukmd/pipeline/motion/motion.h"
#include "ukmd/pipeline/motion/motion_joint.h"
#include "ukmd/pipeline/run/run_config.h"
#include "ukmd/pipeline/output/shape_result.h"
#include "ukmd/pipeline/load/synthetic.h"

namespace fs = std::filesystem;
using namespace ukmd;
using namespace ukmd::pipeline;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Angle between two lines (sign folded), degrees.
double axis_error_deg(const Vec3d& a, const Vec3d& g) {
  const double d = std::abs(a.normalized().dot(g.normalized()));
  return std::acos(std::min(1.0, d)) * 180.0 / M_PI;
}

// Distance from p to the line through c along g, as a percentage of diag.
double pivot_error_pct(const Vec3d& p, const Vec3d& c, const Vec3d& g, double diag) {
  const Vec3d e = p - c;
  const Vec3d gn = g.normalized();
  return (e - gn * e.dot(gn)).norm() / diag * 100.0;
}

// The command line.
struct DemoArgs {
  std::string category = "laptop";
  int count = 8;
  uint64_t seed = 0;
  int threads = 0;
  int targets = 5;
  std::string profile = "fast";
  std::string out, input;
  int max_joints = 0;
  std::string targets_by = "next";
  std::string types = "both";
  bool slider_box_axes = false, slider_clearance = false, slider_ybox_axes = false, hinge_box_axes = false;
};

void add_options(CLI::App& app, DemoArgs& a) {
  app.add_option("--category", a.category, "cabinet | laptop | box | bucket")->capture_default_str();
  app.add_option("--count", a.count, "shapes to generate")->capture_default_str()->check(CLI::Range(2, 200));
  app.add_option("--seed", a.seed, "seed of generation, sampling and pose variation")->capture_default_str();
  app.add_option("--threads", a.threads, "threads (0: all cores)")
      ->check(CLI::Range(0, ukmd::kMaxThreads))
      ->capture_default_str();
  app.add_option("--targets", a.targets, "targets per source joint (k)")
      ->capture_default_str()
      ->check(CLI::Range(1, 16));
  app.add_option("--profile", a.profile, "fast | paper")
      ->capture_default_str()
      ->check(CLI::IsMember({"fast", "paper"}));
  app.add_option("-o,--out", a.out, "folder for the generated category (default: a temporary folder)");
  app.add_option("--input", a.input, "a real category folder (PartNet-Mobility layout) instead of a synthetic one");
  app.add_option("--max-joints", a.max_joints, "fit at most this many joints of each type (0: all)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--targets-by", a.targets_by, "next (in loading order) | nearest (§3 joint alignment)")
      ->capture_default_str()
      ->check(CLI::IsMember({"next", "nearest"}));
  app.add_option("--types", a.types, "hinge | slider | both")
      ->capture_default_str()
      ->check(CLI::IsMember({"hinge", "slider", "both"}));
  app.add_flag("--slider-box-axes", a.slider_box_axes, "slider directions held at the moving part's box axes");
  app.add_flag("--hinge-box-axes", a.hinge_box_axes, "hinge axes held at the moving part's box axes");
  app.add_flag("--slider-clearance", a.slider_clearance,
               "with --slider-box-axes: only the axes the part can slide along");
  app.add_flag("--slider-ybox-axes", a.slider_ybox_axes,
               "with --slider-box-axes: the Y-aligned box's axes held as well");
}

// The category folder to load: --input, or a synthetic category written for the run.
fs::path input_folder(const DemoArgs& a) {
  if (!a.input.empty()) return a.input;
  const SynthCategory cat = synth_category_from_string(a.category);
  const fs::path dir =
      a.out.empty() ? fs::temp_directory_path() / ("ukmd-demo-" + std::to_string(a.seed)) : fs::path(a.out);
  fs::remove_all(dir / std::string(model_cat(cat)));
  write_synthetic_collection(cat, a.count, a.seed, dir);
  return dir / std::string(model_cat(cat));
}

// One group per source joint of the given type (at most --max-joints). Targets of the GT type:
// the next k in loading order (`next`), or the k nearest by the rigid joint alignment of §3
// (`nearest`, the method's grouping at fast settings; on StorageFurniture it picks the mirrored
// door of the same cabinet more often).
std::vector<MotionGroup> demo_groups(const Dataset& data, const std::vector<int32_t>& of_type, const DemoArgs& a) {
  Grouping grp;
  if (a.targets_by == "nearest") {
    std::vector<Joint> sub;
    for (int32_t i : of_type) sub.push_back(data.joints[size_t(i)]);
    GroupingConfig gc = RunConfig::make("fast").grouping;
    gc.cluster_size = std::min<int>(a.targets, int(sub.size()) - 1);
    grp = compute_grouping(sub, gc);
  }
  std::vector<MotionGroup> groups;
  const size_t n_src = a.max_joints > 0 ? std::min(of_type.size(), size_t(a.max_joints)) : of_type.size();
  for (size_t i = 0; i < n_src; ++i) {
    MotionGroup g{of_type[i], {}};
    if (a.targets_by == "nearest") {
      for (int32_t t : grp.clusters[i]) g.targets.push_back(of_type[size_t(t)]);
    } else {
      for (size_t k = 1; k <= of_type.size() - 1 && int(g.targets.size()) < a.targets; ++k)
        g.targets.push_back(of_type[(i + k) % of_type.size()]);
    }
    groups.push_back(std::move(g));
  }
  return groups;
}

// The errors of every fitted joint, for the summary lines.
struct Tally {
  std::vector<double> axis, pivot;
  static double mean(const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s / double(v.size());
  }
  static double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : (v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]));
  }
  void print(double total_s) const {
    std::printf("\nmean axis error %.2f° over %zu joints", mean(axis), axis.size());
    if (!pivot.empty())
      std::printf(", mean pivot error %.2f%% of the part diagonal over %zu hinges", mean(pivot), pivot.size());
    std::printf("; total %.1f s\n", total_s);
    std::printf("median axis error %.2f°", median(axis));
    if (!pivot.empty()) std::printf(", median pivot error %.2f%%", median(pivot));
    std::printf("\n");
  }
};

// One line per fitted joint: its axis and values beside the ground truth.
void print_fit(const Joint& j, const MotionFit& f, MotionType type, Tally& tally) {
  const Vec3d axis = f.axis_snapped.cast<double>();
  const double ae = axis_error_deg(axis, j.gt.axis);
  const Eigen::Vector3f ext = j.mov_pc.colwise().maxCoeff() - j.mov_pc.colwise().minCoeff();
  std::string values;
  for (float v : f.values) values += (values.empty() ? "" : " ") + std::to_string(v).substr(0, 6);
  char pe[32] = "      -";
  if (type == MotionType::kRotation) {
    const double p = pivot_error_pct(f.pivot.cast<double>(), j.gt.center, j.gt.axis, ext.cast<double>().norm());
    std::snprintf(pe, sizeof pe, "%8.2f%%", p);
    tally.pivot.push_back(p);
  }
  std::printf("%-8s %-5d %-11s (%6.3f, %6.3f, %6.3f)    %8.2f° %9s %s\n", j.shape_id.c_str(), j.part_id,
              motion_name(type).data(), axis.x(), axis.y(), axis.z(), ae, pe, values.c_str());
  tally.axis.push_back(ae);
}

// The motion configuration of `type` the demo's flags ask for; the slider's also decides which
// directions the clearance gate measures.
MotionConfig demo_motion_config(const DemoArgs& a, MotionType type) {
  MotionConfig cfg = MotionConfig::make(type, profile_from_name(a.profile));
  cfg.slider_box_axes = a.slider_box_axes;
  cfg.slider_clearance = a.slider_clearance;
  cfg.slider_ybox_axes = a.slider_ybox_axes;
  cfg.hinge_box_axes = a.hinge_box_axes;
  return cfg;
}

// Fits every joint of one GT type and prints each; nothing when fewer than 2 joints have it.
void fit_type(const Dataset& data, const std::vector<MotionJoint>& joints, MotionType type, const DemoArgs& a,
              Tally& tally) {
  std::vector<int32_t> of_type;
  for (const Joint& j : data.joints)
    if (j.gt.type == type) of_type.push_back(j.index);
  if (of_type.size() < 2) return;
  const std::vector<MotionGroup> groups = demo_groups(data, of_type, a);
  const auto tf = std::chrono::steady_clock::now();
  const std::vector<MotionFit> fits = fit_motion(joints, groups, demo_motion_config(a, type));
  for (size_t g = 0; g < groups.size(); ++g) print_fit(data.joints[groups[g].source], fits[g], type, tally);
  std::printf("  (%zu %s groups fitted in %.1f s, %s profile)\n", groups.size(), motion_name(type).data(),
              seconds_since(tf), a.profile.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Fit the motions of a synthetic category with the ukmd engine"};
  DemoArgs a;
  add_options(app, a);
  CLI11_PARSE(app, argc, argv);
  try {
    set_num_threads(a.threads);
    const auto t0 = std::chrono::steady_clock::now();
    const fs::path folder = input_folder(a);
    LoadConfig load;
    load.seed = a.seed;
    const Dataset data = load_dataset(folder, load);
    std::printf("ukmd demo: %zu %s shapes in %s, %zu joints loaded (%zu drops) in %.1f s, %d threads\n",
                data.shapes.size(), a.input.empty() ? "synthetic" : "real", folder.string().c_str(), data.joints.size(),
                data.drops.size(), seconds_since(t0), num_threads());
    std::vector<MotionJoint> joints;
    joints.reserve(data.joints.size());
    for (const Joint& j : data.joints) joints.push_back(motion_joint_from(j));
    if (a.slider_clearance) measure_clearance(data, joints, demo_motion_config(a, MotionType::kTranslation));
    std::printf("\n%-8s %-5s %-11s %-26s %9s %9s %-s\n", "shape", "part", "type", "axis (snapped)", "axis err",
                "pivot err", "values per target");
    Tally tally;
    for (MotionType type : {MotionType::kRotation, MotionType::kTranslation})
      if (a.types == "both" || (type == MotionType::kRotation) == (a.types == "hinge"))
        fit_type(data, joints, type, a, tally);
    if (tally.axis.empty()) {
      std::fprintf(stderr, "ukmd-demo: no movable joints to fit\n");
      return 1;
    }
    tally.print(seconds_since(t0));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ukmd-demo: %s\n", e.what());
    return 1;
  }
}
