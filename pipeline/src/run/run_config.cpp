// RunConfig profiles and JSON (run_config.h). One visitor names every field once, so the JSON
// writer, the reader and the unknown-key check cannot drift apart.
#include "ukmd/pipeline/run/run_config.h"

#include <nlohmann/json.hpp>

#include "ukmd/nn/pointnet.h"
#include "ukmd/pipeline/motion/motion_init.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>

namespace ukmd::pipeline {

namespace {

using nlohmann::json;

template <class E>
struct EnumNames;
template <>
struct EnumNames<SamplingWeights> {
  static constexpr std::pair<SamplingWeights, const char*> v[] = {{SamplingWeights::kSoftmaxExp, "softmax_exp"},
                                                                  {SamplingWeights::kExp, "exp"}};
};
template <>
struct EnumNames<ForcedStatic> {
  static constexpr std::pair<ForcedStatic, const char*> v[] = {{ForcedStatic::kPartZero, "part_zero"},
                                                               {ForcedStatic::kLargestArea, "largest_area"},
                                                               {ForcedStatic::kNone, "none"}};
};
template <>
struct EnumNames<IterationChoice> {
  static constexpr std::pair<IterationChoice, const char*> v[] = {
      {IterationChoice::kGroupLoss, "group_loss"}, {IterationChoice::kValidationHalf, "validation_half"}};
};
template <>
struct EnumNames<TypeChoice> {
  static constexpr std::pair<TypeChoice, const char*> v[] = {
      {TypeChoice::kConfidence, "confidence"},
      {TypeChoice::kStrictConfidence, "strict_confidence"},
      {TypeChoice::kStrictCount, "strict_count"},
      {TypeChoice::kBestQuarter, "best_quarter"},
      {TypeChoice::kBestQuarterAdjusted, "best_quarter_adjusted"}};
};
template <>
struct EnumNames<MotionProfile> {
  static constexpr std::pair<MotionProfile, const char*> v[] = {{MotionProfile::Paper, "paper"},
                                                                {MotionProfile::Fast, "fast"}};
};
template <>
struct EnumNames<PreGraphMethod> {
  static constexpr std::pair<PreGraphMethod, const char*> v[] = {{PreGraphMethod::kSampled, "sampled"},
                                                                 {PreGraphMethod::kSstkMesh, "sstk_mesh"}};
};

template <class E>
json enum_to_json(E e) {
  for (const auto& [k, name] : EnumNames<E>::v)
    if (k == e) return name;
  return "?";
}
template <class E>
void enum_from_json(const json& j, E& e, const std::string& key) {
  if (j.is_string())
    for (const auto& [k, name] : EnumNames<E>::v)
      if (j.get<std::string>() == name) {
        e = k;
        return;
      }
  throw std::invalid_argument("[pipeline] config: bad value for " + key + ": " + j.dump());
}

// Calls v(dotted_key, field, resume) for every field; `resume` says whether a resumed run
// may change the key (the resolve keys act only after the last checkpoint).
template <class V>
void visit_fields(RunConfig& c, V&& v) {
  v("profile", c.profile, Resume::kFixed);
  v("seed", c.seed, Resume::kFixed);
  LoadConfig& l = c.load;
  v("load.category", l.category, Resume::kFixed);
  v("load.pose_level", l.pose_level, Resume::kFixed);
  v("load.random_up_rotation", l.random_up_rotation, Resume::kFixed);
  v("load.fix_slider_child_centre", l.fix_slider_child_centre, Resume::kFixed);
  v("load.pre_graph", l.pre_graph, Resume::kFixed);
  v("load.pre_graph_threshold", l.pre_graph_threshold, Resume::kFixed);
  v("load.pre_graph_samples", l.pre_graph_samples, Resume::kFixed);
  v("load.root_samples", l.root_samples, Resume::kFixed);
  v("load.root_band", l.root_band, Resume::kFixed);
  v("load.relabel_roots_after_filter", l.relabel_roots_after_filter, Resume::kFixed);
  v("load.filter_samples", l.filter_samples, Resume::kFixed);
  v("load.small_part_ratio", l.small_part_ratio, Resume::kFixed);
  v("load.graph_samples", l.graph_samples, Resume::kFixed);
  v("load.graph_threshold", l.graph_threshold, Resume::kFixed);
  v("load.graph_fresh_samples", l.graph_fresh_samples, Resume::kFixed);
  v("load.graph_fallback_all_parts", l.graph_fallback_all_parts, Resume::kFixed);
  v("load.part_points", l.part_points, Resume::kFixed);
  v("load.base_neighbours", l.base_neighbours, Resume::kFixed);
  v("load.base_pool_samples", l.base_pool_samples, Resume::kFixed);
  v("load.contact_fraction", l.contact_fraction, Resume::kFixed);
  v("load.contact_step", l.contact_step, Resume::kFixed);
  v("load.unknown_joint_as_static", l.unknown_joint_as_static, Resume::kFixed);
  GroupingConfig& g = c.grouping;
  v("grouping.points", g.points, Resume::kFixed);
  v("grouping.restarts", g.restarts, Resume::kFixed);
  v("grouping.epochs", g.epochs, Resume::kFixed);
  v("grouping.lr", g.lr, Resume::kFixed);
  v("grouping.warm_start_translations", g.warm_start_translations, Resume::kFixed);
  v("grouping.converge_window", g.converge_window, Resume::kFixed);
  v("grouping.converge_tol", g.converge_tol, Resume::kFixed);
  v("grouping.min_epochs", g.min_epochs, Resume::kFixed);
  v("grouping.amplifier", g.amplifier, Resume::kFixed);
  v("grouping.mismatch_penalty", g.mismatch_penalty, Resume::kFixed);
  v("grouping.cluster_size", g.cluster_size, Resume::kFixed);
  v("grouping.candidates", g.candidates, Resume::kFixed);
  v("grouping.candidate_points", g.candidate_points, Resume::kFixed);
  v("grouping.candidate_epochs", g.candidate_epochs, Resume::kFixed);
  IterationConfig& it = c.iteration;
  v("iteration.iterations", it.iterations, Resume::kFixed);
  v("iteration.targets", it.targets, Resume::kFixed);
  v("iteration.validation_targets", it.validation_targets, Resume::kFixed);
  v("iteration.greedy_last", it.greedy_last, Resume::kFixed);
  v("iteration.sampling", it.sampling, Resume::kFixed);
  v("iteration.sampling_temperature", it.sampling_temperature, Resume::kFixed);
  v("iteration.train_after_iteration0", it.train_after_iteration0, Resume::kFixed);
  EncoderTrainConfig& e = c.encoder;
  v("encoder.epochs", e.epochs, Resume::kFixed);
  v("encoder.lr", e.lr, Resume::kFixed);
  v("encoder.batch", e.batch, Resume::kFixed);
  v("encoder.chunk", e.chunk, Resume::kFixed);
  v("encoder.points", e.points, Resume::kFixed);
  v("encoder.paper_variant", e.paper_variant, Resume::kFixed);
  v("encoder.enc_dim", e.enc_dim, Resume::kFixed);
  v("motion.profile", c.motion_profile, Resume::kFixed);
  v("motion.epochs", c.motion_epochs, Resume::kFixed);
  v("motion.slider_box_axes", c.motion_slider_box_axes, Resume::kFixed);
  v("motion.slider_clearance", c.motion_slider_clearance, Resume::kFixed);
  v("motion.slider_ybox_axes", c.motion_slider_ybox_axes, Resume::kFixed);
  v("motion.slider_distinct_degrees", c.motion_slider_distinct_degrees, Resume::kFixed);
  v("motion.hinge_box_axes", c.motion_hinge_box_axes, Resume::kFixed);
  v("motion.validation_pair_stop", c.motion_validation_pair_stop, Resume::kFixed);
  v("motion.validation_full_epochs", c.motion_validation_full_epochs, Resume::kFixed);
  v("motion.full_epochs", c.motion_full_epochs, Resume::kFixed);
  v("motion.prune_epochs", c.motion_prune_epochs, Resume::kFixed);
  v("motion.coarse_stop", c.motion_coarse_stop, Resume::kFixed);
  v("motion.select_pairs", c.motion_select_pairs, Resume::kFixed);
  ResolveConfig& r = c.resolve;
  v("resolve.iteration_choice", r.iteration_choice, Resume::kMayChange);
  v("resolve.first_iteration", r.first_iteration, Resume::kMayChange);
  v("resolve.valid_error", r.range.valid_error, Resume::kMayChange);
  v("resolve.lambda_valid", r.range.lambda_valid, Resume::kMayChange);
  v("resolve.lambda_bins", r.range.lambda_bins, Resume::kMayChange);
  v("resolve.min_bins", r.range.min_bins, Resume::kMayChange);
  v("resolve.range_best_quarter", r.range.best_quarter, Resume::kMayChange);
  v("resolve.range_extension", r.range.extension, Resume::kMayChange);
  v("resolve.k3", r.k3, Resume::kMayChange);
  v("resolve.k4_moving", r.k4_moving, Resume::kMayChange);
  v("resolve.k5_base", r.k5_base, Resume::kMayChange);
  v("resolve.force_most_movable", r.force_most_movable, Resume::kMayChange);
  v("resolve.force_most_static", r.force_most_static, Resume::kMayChange);
  v("resolve.force_static_needs_root", r.force_static_needs_root, Resume::kMayChange);
  v("resolve.root_static_weight", r.root_static_weight, Resume::kMayChange);
  v("resolve.support_footprint", r.support_footprint, Resume::kMayChange);
  v("resolve.forced_static", r.forced_static, Resume::kMayChange);
  v("resolve.sigma_samples", r.sigma_samples, Resume::kMayChange);
  v("resolve.type_valid_error", r.type_valid_error, Resume::kMayChange);
  v("resolve.type_choice", r.type_choice, Resume::kMayChange);
  v("resolve.symmetric_hinge_axis", r.symmetric_hinge_axis, Resume::kMayChange);
  v("resolve.symmetric_full_turn", r.symmetric_full_turn, Resume::kMayChange);
  v("resolve.nfold_symmetric_axis", r.nfold_symmetric_axis, Resume::kMayChange);
  v("resolve.contact_pivot_spread", r.contact_pivot_spread, Resume::kMayChange);
  v("resolve.contact_axis_elongation", r.contact_axis_elongation, Resume::kMayChange);
  v("resolve.frame_axis_degrees", r.frame_axis_degrees, Resume::kMayChange);
  v("resolve.slider_upright_degrees", r.slider_upright_degrees, Resume::kMayChange);
  v("resolve.flat_slider_ratio", r.flat_slider_ratio, Resume::kMayChange);
  v("resolve.symmetric_slider_turns", r.symmetric_slider_turns, Resume::kMayChange);
  v("resolve.type_local_weight", r.type_local_weight, Resume::kMayChange);
  v("resolve.trust_fit_scale", r.trust_fit_scale, Resume::kMayChange);
  v("resolve.type_blocked_margin", r.type_blocked_margin, Resume::kMayChange);
  v("resolve.box_turn_tolerance", r.box_turn_tolerance, Resume::kMayChange);
  v("resolve.range_clearance", r.range_clearance, Resume::kMayChange);
  v("resolve.two_part_root_static", r.two_part_root_static, Resume::kMayChange);
  v("split.train_fraction", c.split.train_fraction, Resume::kFixed);
  v("split.seed", c.split.seed, Resume::kFixed);
}

json::json_pointer pointer_of(const std::string& dotted) {
  std::string p = "/" + dotted;
  for (char& ch : p)
    if (ch == '.') ch = '/';
  return json::json_pointer(p);
}

template <class T>
void read_value(const json& j, T& out, const std::string& key) {
  try {
    if constexpr (std::is_same_v<T, bool>) {
      if (!j.is_boolean()) throw std::invalid_argument("not a boolean");
      out = j.get<bool>();
    } else if constexpr (std::is_integral_v<T>) {
      if (!j.is_number_integer()) throw std::invalid_argument("not an integer");
      out = j.get<T>();
    } else if constexpr (std::is_floating_point_v<T>) {
      if (!j.is_number()) throw std::invalid_argument("not a number");
      out = j.get<T>();
    } else if constexpr (std::is_same_v<T, std::string>) {
      if (!j.is_string()) throw std::invalid_argument("not a string");
      out = j.get<std::string>();
    } else {
      enum_from_json(j, out, key);
    }
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument("[pipeline] config: bad value for " + key + ": " + j.dump());
  } catch (const json::exception&) {
    throw std::invalid_argument("[pipeline] config: bad value for " + key + ": " + j.dump());
  }
}

template <class T>
json write_value(const T& v) {
  if constexpr (std::is_arithmetic_v<T> || std::is_same_v<T, std::string>) return v;
  else return enum_to_json(v);
}

void flatten(const json& j, const std::string& prefix, std::map<std::string, const json*>& out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it->is_object()) flatten(*it, key, out);
    else out[key] = &*it;
  }
}

}  // namespace

RunConfig RunConfig::make(MotionProfile profile) {
  RunConfig c;
  if (profile == MotionProfile::Paper) return c;
  c.profile = MotionProfile::Fast;
  // Loading: 512-point joint clouds. The part graph and the filters keep the paper's sample
  // counts: with 1024 filter samples sparse sampling split parts into several point components,
  // and Dishwasher lost 4 of its 7 shapes to the multi-component filter (loading is seconds).
  c.load.part_points = 512;
  c.load.base_pool_samples = 2048;
  // §3 on 128-point clouds, fewer epochs with a convergence stop.
  c.grouping.points = 128;
  c.grouping.epochs = 200;
  c.grouping.lr = 0.02;
  c.grouping.converge_window = 25;
  c.grouping.converge_tol = 1e-3;
  c.grouping.min_epochs = 50;
  // Pair pruning from 152 joints on (GroupingConfig::candidates): every shared category has
  // fewer, so their groupings are those of every pair; at 1000 joints the full grouping would
  // take most of a run (bench/RESULTS.md, time against joints).
  c.grouping.candidates = 150;
  // §5: iteration 0 and two embedding iterations (sample, then greedy).
  c.iteration.iterations = 3;
  c.iteration.greedy_last = 1;
  c.encoder.epochs = 8;
  c.encoder.points = 128;
  c.motion_profile = MotionProfile::Fast;
  c.resolve.sigma_samples = 1000;
  return c;
}

void apply_demo_sizes(RunConfig& c) {
  // Point counts and motion epochs stay those of the profile: at 256 points and 300 epochs
  // the hinge axes of synthetic laptops and buckets came out 8-15 degrees off on average.
  c.iteration.iterations = std::min(c.iteration.iterations, 2);
  c.iteration.greedy_last = 1;
  c.grouping.cluster_size = 8;
  c.iteration.validation_targets = 8;
  c.encoder.epochs = 4;
  c.encoder.points = 64;
}

MotionConfig RunConfig::motion(MotionType type) const {
  MotionConfig m = MotionConfig::make(type, motion_profile);
  m.slider_box_axes = motion_slider_box_axes;
  m.slider_clearance = motion_slider_clearance;
  m.slider_ybox_axes = motion_slider_ybox_axes;
  m.slider_distinct_degrees = motion_slider_distinct_degrees;
  m.hinge_box_axes = motion_hinge_box_axes;
  m.validation_pair_stop = motion_validation_pair_stop;
  if (motion_validation_full_epochs >= 0) m.validation_full_epochs = motion_validation_full_epochs;
  if (motion_full_epochs >= 0) m.full_epochs = motion_full_epochs;
  if (motion_prune_epochs >= 0) m.prune_epochs = motion_prune_epochs;
  m.coarse_stop = motion_coarse_stop;
  m.select_pairs = motion_select_pairs;
  if (motion_epochs > 0) {
    m.epochs = m.validation_epochs = motion_epochs;
    m.min_epochs = std::min(m.min_epochs, motion_epochs);
    m.coarse_epochs = std::min(m.coarse_epochs, motion_epochs / 2);
  }
  m.seed = seed;
  return m;
}

namespace {

// A phase of at most `epochs` epochs that may stop once `least` have run.
double expected_epochs(int least, int epochs, bool stops) {
  return stops ? 0.5 * (std::clamp(least, 0, epochs) + epochs) : double(epochs);
}

// A coarse phase of `coarse` epochs after `before`, then `full` epochs at full resolution:
// each stops after min_epochs in all (the coarse one only with coarse_stop), the full one
// after at least a window of its own. Work ~ points of one cloud x the other's, since
// brute-force nearest neighbours dominate an epoch.
double phases_work(const MotionConfig& m, int before, int coarse, int full, double points) {
  const bool stops = m.converge_window > 0;
  const double cp = double(m.coarse_points) * m.coarse_points;
  const int least_full =
      coarse > 0 ? std::max(m.converge_window + 1, m.min_epochs - before - coarse) : m.min_epochs - before;
  return expected_epochs(m.min_epochs - before, coarse, stops && m.coarse_stop) * cp +
         expected_epochs(least_full, full, stops) * points * points;
}

double motion_fit_work(const MotionConfig& m, double points) {
  const bool hinge = m.type == MotionType::kRotation;
  const int options = hinge ? int(m.prealign_option1) + int(m.prealign_option2) : 1;
  const int inits = options * motion_init_count(m);
  if (m.profile == MotionProfile::Fast && m.coarse_points > 0 && m.coarse_epochs > 0) {
    const int coarse = std::min(m.coarse_epochs, m.epochs), rest = m.epochs - coarse;
    const int kept = m.keep_inits > 0 ? std::min(m.keep_inits, inits) : inits;
    const int full = m.full_epochs > 0 ? std::min(m.full_epochs, rest) : rest;
    const bool prune = m.prune_epochs > 0 && m.prune_epochs < coarse;
    const int alive = prune && m.prune_keep > 0 ? std::min(m.prune_keep, inits) : inits;
    const double coarse_runs =
        prune ? inits * double(m.prune_epochs) + alive * double(coarse - m.prune_epochs) : inits * double(coarse);
    return coarse_runs * m.coarse_points * m.coarse_points + kept * phases_work(m, coarse, rest - full, full, points);
  }
  return inits * expected_epochs(m.min_epochs, m.epochs, m.converge_window > 0) * points * points;
}

// One validation pair: the coarse epochs, then the last validation_full_epochs at full size.
double validation_work(const MotionConfig& m, double points) {
  const bool coarse = m.coarse_points > 0 && m.validation_full_epochs > 0;
  const int c = coarse ? std::max(0, m.validation_epochs - m.validation_full_epochs) : 0;
  return phases_work(m, 0, c, m.validation_epochs - c, points);
}

}  // namespace

std::vector<StepWork> run_step_work(const RunConfig& c, int joints) {
  const double n = std::max(joints, 0);
  const int cluster = std::max(1, std::min(c.grouping.cluster_size, joints - 1));
  const int k = std::min(c.iteration.targets, cluster), kv = std::min(c.iteration.validation_targets, cluster);
  const GroupingConfig& g = c.grouping;
  const double g_epochs = g.converge_window > 0 ? 0.5 * (std::min(g.min_epochs, g.epochs) + g.epochs) : g.epochs;
  std::vector<StepWork> w{{n * n * g.restarts * g_epochs * double(g.points) * g.points, 0, 0}};
  nn::PointNetConfig pc;
  pc.out_dim = c.encoder.enc_dim;
  const double steps_per_epoch = std::ceil(n / std::max(1, c.encoder.batch));
  // Every Adam step encodes all joints forward and backward (about 3x the forward flops).
  const double encoder = c.encoder.epochs * steps_per_epoch * n * 3.0 *
                         nn::PointNetEncoder<float>::forward_flops(pc, 2 * int64_t(c.encoder.points)) /
                         kEncoderFlopsPerUnit;
  for (int it = 0; it < c.iteration.iterations; ++it)
    for (MotionType t : {MotionType::kRotation, MotionType::kTranslation}) {
      const MotionConfig m = c.motion(t);
      const bool trains = it >= 1 || c.iteration.train_after_iteration0;
      const double pts = c.load.part_points;
      w.push_back({n * k * motion_fit_work(m, pts), trains ? encoder : 0.0, n * kv * validation_work(m, pts)});
    }
  return w;
}

void RunConfig::validate() const {
  auto need = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("[pipeline] config: ") + what);
  };
  load.validate();
  need(grouping.points >= 8, "grouping.points must be >= 8");
  need(grouping.points <= load.part_points, "grouping.points must be <= load.part_points");
  need(grouping.restarts >= 1 && grouping.epochs >= 1, "grouping.restarts and epochs must be >= 1");
  need(grouping.cluster_size >= 1, "grouping.cluster_size must be >= 1");
  need(grouping.candidates == 0 || grouping.candidates >= grouping.cluster_size,
       "grouping.candidates must be 0 (every pair) or >= grouping.cluster_size");
  need(grouping.candidate_points >= 8 && grouping.candidate_epochs >= 1,
       "grouping.candidate_points must be >= 8 and grouping.candidate_epochs >= 1");
  need(iteration.iterations >= 1, "iteration.iterations must be >= 1");
  need(iteration.targets >= 1 && iteration.targets <= grouping.cluster_size,
       "iteration.targets must be in 1..grouping.cluster_size");
  need(iteration.validation_targets >= 1 && iteration.validation_targets <= grouping.cluster_size,
       "iteration.validation_targets must be in 1..grouping.cluster_size");
  need(motion_select_pairs >= 0, "motion.select_pairs must be >= 0 (0: every target)");
  need(resolve.first_iteration >= 0, "resolve.first_iteration must be >= 0");
  need(encoder.epochs >= 0 && encoder.batch >= 1 && encoder.chunk >= 2 && encoder.points >= 2,
       "encoder: epochs >= 0, batch >= 1, chunk >= 2, points >= 2");
  need(encoder.points <= load.part_points, "encoder.points must be <= load.part_points");
  need(split.train_fraction >= 0 && split.train_fraction <= 1, "split.train_fraction must be in [0, 1]");
  need(resolve.sigma_samples >= 4, "resolve.sigma_samples must be >= 4");
  need(resolve.type_valid_error >= 0, "resolve.type_valid_error must be >= 0");
  need(resolve.root_static_weight > 0, "resolve.root_static_weight must be > 0");
  need(resolve.support_footprint >= 0 && resolve.support_footprint <= 1, "resolve.support_footprint must be in [0, 1]");
  need(resolve.trust_fit_scale > 0, "resolve.trust_fit_scale must be > 0");
  need(resolve.type_blocked_margin >= 0 && resolve.type_blocked_margin <= 1,
       "resolve.type_blocked_margin must be in [0, 1]");
  need(resolve.contact_pivot_spread >= 0, "resolve.contact_pivot_spread must be >= 0");
  need(resolve.contact_axis_elongation >= 0, "resolve.contact_axis_elongation must be >= 0");
  need(resolve.frame_axis_degrees >= 0 && resolve.frame_axis_degrees < 45,
       "resolve.frame_axis_degrees must be in [0, 45)");
  need(resolve.slider_upright_degrees >= 0 && resolve.slider_upright_degrees < 45,
       "resolve.slider_upright_degrees must be in [0, 45)");
  need(resolve.flat_slider_ratio >= 0 && resolve.flat_slider_ratio <= 1, "resolve.flat_slider_ratio must be in [0, 1]");
  need(resolve.type_local_weight < 1, "resolve.type_local_weight must be < 1 (negative: as fitted)");
  need(resolve.range.extension >= 0 && resolve.range.extension <= 4, "resolve.range_extension must be in [0, 4]");
  need(resolve.box_turn_tolerance >= 0 && resolve.box_turn_tolerance < 0.75,
       "resolve.box_turn_tolerance must be in [0, 0.75) radians");
  need(resolve.range_clearance >= 0 && resolve.range_clearance < 1, "resolve.range_clearance must be in [0, 1)");
  need(resolve.type_choice != TypeChoice::kStrictCount || resolve.type_valid_error > 0,
       "resolve.type_choice strict_count needs resolve.type_valid_error > 0");
  need(!motion_slider_clearance || motion_slider_box_axes, "motion.slider_clearance needs motion.slider_box_axes");
  need(!motion_slider_ybox_axes || motion_slider_box_axes, "motion.slider_ybox_axes needs motion.slider_box_axes");
  need(motion_slider_distinct_degrees >= 0 && motion_slider_distinct_degrees <= 90,
       "motion.slider_distinct_degrees must be in [0, 90]");
}

nlohmann::json run_config_to_json(const RunConfig& c_in) {
  RunConfig c = c_in;
  json j = json::object();
  visit_fields(c, [&](const char* key, auto& v, Resume) { j[pointer_of(key)] = write_value(v); });
  return j;
}

void apply_run_config_json(const nlohmann::json& j, RunConfig& c) {
  if (!j.is_object()) throw std::invalid_argument("[pipeline] config: the top level must be an object");
  std::map<std::string, const json*> given;
  flatten(j, "", given);
  std::map<std::string, std::function<void(const json&)>> setters;
  visit_fields(c, [&](const char* key, auto& v, Resume) {
    const std::string k = key;
    setters[k] = [&v, k](const json& x) { read_value(x, v, k); };
  });
  for (const auto& [k, val] : given) {
    auto it = setters.find(k);
    if (it == setters.end()) throw std::invalid_argument("[pipeline] config: unknown key " + k);
    it->second(*val);
  }
}

void apply_keys_absent_from(const nlohmann::json& j, RunConfig& c) {
  const auto absent = [&](const char* key) { return !j.contains(pointer_of(key)); };
  if (absent("motion.slider_ybox_axes")) c.motion_slider_ybox_axes = false;
  if (absent("resolve.symmetric_full_turn")) c.resolve.symmetric_full_turn = false;
  if (absent("resolve.nfold_symmetric_axis")) c.resolve.nfold_symmetric_axis = false;
  if (absent("resolve.range_best_quarter")) c.resolve.range.best_quarter = false;
  if (absent("resolve.range_extension")) c.resolve.range.extension = 0;
  if (absent("resolve.contact_pivot_spread")) c.resolve.contact_pivot_spread = 0;
  if (absent("resolve.support_footprint")) c.resolve.support_footprint = 0;
  if (absent("resolve.contact_axis_elongation")) c.resolve.contact_axis_elongation = 0;
  if (absent("resolve.force_static_needs_root")) c.resolve.force_static_needs_root = false;
  if (absent("resolve.frame_axis_degrees")) c.resolve.frame_axis_degrees = 0;
  if (absent("resolve.slider_upright_degrees")) c.resolve.slider_upright_degrees = 0;
  if (absent("resolve.flat_slider_ratio")) c.resolve.flat_slider_ratio = 0;
  if (absent("resolve.symmetric_slider_turns")) c.resolve.symmetric_slider_turns = false;
  if (absent("resolve.type_local_weight")) c.resolve.type_local_weight = -1;
  if (absent("resolve.range_clearance")) c.resolve.range_clearance = 0;
  if (absent("resolve.two_part_root_static")) c.resolve.two_part_root_static = false;
}

std::vector<ConfigDifference> config_differences(const RunConfig& a_in, const RunConfig& b_in) {
  RunConfig a = a_in, b = b_in;
  std::map<std::string, std::pair<json, Resume>> left;
  visit_fields(a, [&](const char* key, auto& v, Resume r) { left[key] = {write_value(v), r}; });
  std::vector<ConfigDifference> out;
  visit_fields(b, [&](const char* key, auto& v, Resume) {
    const auto& [was, r] = left.at(key);
    const json now = write_value(v);
    if (was != now) out.push_back({key, was.dump(), now.dump(), r == Resume::kMayChange});
  });
  return out;
}

}  // namespace ukmd::pipeline
