// Whole-category driver (run.h).
#include "ukmd/pipeline/run.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>

#include <fmt/format.h>

#include "ukmd/engine/box.h"
#include "ukmd/engine/file.h"
#include "ukmd/engine/mesh.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/sampling.h"
#include "ukmd/pipeline/checkpoint.h"
#include "ukmd/pipeline/clearance.h"
#include "ukmd/pipeline/dataset.h"
#include "ukmd/pipeline/embedding.h"
#include "ukmd/pipeline/grouping.h"
#include "ukmd/pipeline/motion.h"
#include "ukmd/pipeline/motion_joint.h"
#include "ukmd/pipeline/resolve.h"
#include "ukmd/pipeline/shape_result.h"
#include "ukmd/pipeline/symmetry.h"

namespace ukmd::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kVersion = "0.1.0";
constexpr int kFormat = 1;

// Stream keys of Rng(seed).split(key), one per random stage.
constexpr uint64_t kKeyEncoder = 0x656e63;   // + type
constexpr uint64_t kKeySample = 0x73616d;    // + 2 it + type
constexpr uint64_t kKeyMeasure = 0x6d6561;   // per shape: sigma and diagonal samples

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string read_file(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  if (!f) throw InputError("[pipeline] cannot read " + p.string());
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

const char* type_key(MotionType t) { return t == MotionType::kRotation ? "rotation" : "translation"; }

// Sigma (mean OBB half-extent) and AABB diagonal of `samples` surface samples of a mesh.
std::pair<double, double> part_measures(const Mesh& mesh, int samples, Rng rng) {
  if (mesh.F.rows() == 0) return {1.0, 1.0};
  const Points P = sample_surface(mesh, samples, rng);
  const Box b = min_volume_box(P);
  const Aabb a = bounding_box(P);
  return {double(b.z.mean()), double((a.hi - a.lo).norm())};
}

// The stages of timing.json in run order: {"stage": {"seconds", "pair_epochs"}}, or (an
// earlier version's) {"stage": seconds}. Times are a report, not state: what does not read
// is left out.
std::vector<StageTime> stages_of(const nlohmann::ordered_json& timing) {
  std::vector<StageTime> out;
  if (!timing.is_object()) return out;
  for (auto it = timing.begin(); it != timing.end(); ++it) {
    const auto& t = it.value();
    const auto& s = t.is_object() && t.contains("seconds") ? t["seconds"] : t;
    const auto e = t.is_object() && t.contains("pair_epochs") ? t["pair_epochs"] : nlohmann::ordered_json(0);
    if (s.is_number() && e.is_number_integer()) out.push_back({it.key(), s.get<double>(), e.get<int64_t>()});
  }
  return out;
}

double total_seconds(std::span<const StageTime> stages) {
  double total = 0;
  for (const StageTime& t : stages) total += t.seconds;
  return total;
}

json stages_json(std::span<const StageTime> stages) {
  const double total = total_seconds(stages);
  json out = json::array();
  for (const StageTime& t : stages)
    out.push_back({{"stage", t.stage},
                   {"seconds", t.seconds},
                   {"share", total > 0 ? t.seconds / total : 0.0},
                   {"pair_epochs", t.pair_epochs},
                   {"pair_epochs_per_second", t.seconds > 0 ? double(t.pair_epochs) / t.seconds : 0.0}});
  return out;
}

}  // namespace

std::string stage_table(std::span<const StageTime> stages) {
  const double total = total_seconds(stages);
  std::string out = fmt::format("{:<18} {:>9} {:>6} {:>14} {:>14}\n", "stage", "seconds", "share", "pair-epochs",
                                "pair-epochs/s");
  for (const StageTime& t : stages)
    out += fmt::format("{:<18} {:>9.1f} {:>5.1f}% {:>14} {:>14.0f}\n", t.stage, t.seconds,
                       total > 0 ? 100.0 * t.seconds / total : 0.0, t.pair_epochs,
                       t.seconds > 0 ? double(t.pair_epochs) / t.seconds : 0.0);
  return out + fmt::format("{:<18} {:>9.1f} {:>5.1f}%\n", "total", total, total > 0 ? 100.0 : 0.0);
}

std::pair<fs::path, RunConfig> checkpointed_run(const fs::path& out) {
  const fs::path p = out / "checkpoints" / "config.json";
  if (!fs::exists(p)) throw InputError("[pipeline] no checkpointed run in " + out.string());
  RunCheckpoint r = parse_run_checkpoint(read_file(p), p.string());
  return {std::move(r.input), std::move(r.config)};
}

Dataset load_run_dataset(const fs::path& input, const RunConfig& cfg) {
  LoadConfig lc = cfg.load;
  lc.seed = cfg.seed;
  return load_dataset(input, lc);
}

RunSummary run_category(const fs::path& input, const fs::path& out, const RunConfig& cfg, const RunOptions& opt) {
  cfg.validate();
  const auto t_start = Clock::now();
  RunSummary sum;
  auto log = [&](const std::string& s) {
    if (opt.log) opt.log(s);
  };
  const fs::path ck = out / "checkpoints";
  const RunCheckpoint this_run{fs::absolute(input).lexically_normal(), cfg};

  // ---- output folder policy
  const bool has_run = fs::exists(ck / "config.json") || fs::exists(out / "run.json") || fs::exists(out / "shapes");
  if (has_run && !opt.resume && !opt.force)
    throw OutputExists("[pipeline] " + out.string() + " already holds a run (use --resume or --force)");
  if (opt.force && !opt.resume) {
    fs::remove_all(ck);
    fs::remove_all(out / "shapes");
    fs::remove(out / "run.json");
  }
  if (opt.resume && fs::exists(ck / "config.json")) {
    // Resolve settings act only after the last checkpoint, so they may change on resume. The
    // checkpoint is read back through the current reader: a key added since it was written
    // takes its default, which is the behaviour the checkpoint was computed with.
    const fs::path cf = ck / "config.json";
    const RunCheckpoint was = parse_run_checkpoint(read_file(cf), cf.string());
    json old = run_config_to_json(was.config), now = run_config_to_json(cfg);
    const bool resolve_changed = old["resolve"] != now["resolve"];
    old.erase("resolve");
    now.erase("resolve");
    if (was.input != this_run.input || old != now)
      throw OutputExists("[pipeline] --resume: the input or configuration differs from the checkpointed run in " +
                         out.string());
    if (resolve_changed) {
      log("resolve settings differ from the checkpointed run: resolving the stored fits again");
      write_file_durable(cf, run_checkpoint_json(this_run));
    }
  }
  // Stage times in run order, kept across sessions of a resumed run.
  nlohmann::ordered_json timing = nlohmann::ordered_json::object();
  if (fs::exists(ck / "timing.json"))
    for (const StageTime& t : stages_of(nlohmann::ordered_json::parse(read_file(ck / "timing.json"), nullptr, false)))
      timing[t.stage] = {{"seconds", t.seconds}, {"pair_epochs", t.pair_epochs}};
  auto record_time = [&](const std::string& stage, double s, int64_t pair_epochs = 0) {
    timing[stage] = {{"seconds", s}, {"pair_epochs", pair_epochs}};
    write_file_durable(ck / "timing.json", timing.dump(1));
  };

  // Progress fraction: steps weighted by their expected work (run_step_work), set once the
  // joint count is known.
  const int iters = cfg.iteration.iterations;
  const int steps = 1 + 2 * iters;
  std::vector<StepWork> work;
  // `within` is the work of `step` already done, in run_step_work's units.
  auto fraction = [&](int step, double within) {
    double total = 0, before = 0;
    for (size_t i = 0; i < work.size(); ++i) total += work[i].total(), before += int(i) < step ? work[i].total() : 0.0;
    if (total <= 0) return 0.0;
    return std::clamp((before + within) / total, 0.0, 1.0);
  };
  // done / total count pairs or groups; `within` (see fraction) defaults to that share of the
  // step's fit work.
  auto report = [&](const std::string& stage, int it, int step, int64_t done, int64_t total, double within = -1) {
    if (!opt.progress) return;
    RunProgress p;
    p.stage = stage;
    p.iteration = it;
    p.step = step;
    p.steps = steps;
    p.done = done;
    p.total = total;
    if (within < 0 && size_t(step) < work.size())
      within = total > 0 ? work[size_t(step)].fit * double(done) / double(total) : 0.0;
    p.fraction = fraction(step, std::max(within, 0.0));
    opt.progress(p);
  };
  auto checkpoint_hit = [&]() {
    ++sum.checkpoints_written;
    return opt.stop_after_checkpoints >= 0 && sum.checkpoints_written >= opt.stop_after_checkpoints;
  };

  // ---- load
  auto t0 = Clock::now();
  report("load", -1, 0, 0, 1);
  const Dataset data = load_run_dataset(input, cfg);
  if (data.joints.size() < 2) throw InputError("[pipeline] " + input.string() + ": the category has fewer than 2 joints");
  // Only now does `out` become a run: input that does not load leaves nothing behind.
  fs::create_directories(ck);
  if (!fs::exists(ck / "config.json")) write_file_durable(ck / "config.json", run_checkpoint_json(this_run));
  record_time("load", since(t0));
  const int32_t N = static_cast<int32_t>(data.joints.size());
  sum.shapes = int(data.shapes.size());
  sum.joints = N;
  for (const Shape& s : data.shapes) sum.parts += int(s.parts.size());
  log("loaded " + std::to_string(sum.shapes) + " shapes, " + std::to_string(N) + " joints, " +
      std::to_string(data.drops.size()) + " drops");
  const int cluster = std::min(cfg.grouping.cluster_size, N - 1);
  work = run_step_work(cfg, N);

  // ---- grouping (§3)
  Grouping grouping;
  if (fs::exists(ck / "grouping.json")) {
    const fs::path gf = ck / "grouping.json";
    grouping = parse_grouping_checkpoint(read_file(gf), N, gf.string());
    ++sum.checkpoints_loaded;
  } else {
    t0 = Clock::now();
    GroupingConfig gc = cfg.grouping;
    gc.cluster_size = cluster;
    grouping = compute_grouping(data.joints, gc, [&](int64_t d, int64_t t) { report("grouping", -1, 0, d, t); });
    write_file_durable(ck / "grouping.json", grouping_checkpoint_json(grouping));
    record_time("grouping", since(t0), grouping.epochs);
    log("grouping done (" + std::to_string(grouping.epochs) + " pair-epochs)");
    if (checkpoint_hit()) return sum;
  }

  // ---- motion iterations (§4, §5, §6.1)
  std::vector<MotionJoint> mj;
  mj.reserve(static_cast<size_t>(N));
  for (const Joint& j : data.joints) mj.push_back(motion_joint_from(j));
  if (cfg.motion_slider_clearance) measure_clearance(data, mj);
  // ann[type][it][joint]
  std::vector<std::vector<TypeAnnotation>> ann[2];
  std::unique_ptr<JointEmbedding> enc[2];
  std::optional<fs::path> enc_file[2];
  double enc_alpha[2] = {1.0, 1.0};
  const int k = std::min(cfg.iteration.targets, cluster);
  const int kv = std::min(cfg.iteration.validation_targets, cluster);
  auto ensure_encoder = [&](int ti) {
    if (enc[ti]) return;
    Rng r = Rng(cfg.seed).split(kKeyEncoder + uint64_t(ti));
    enc[ti] = std::make_unique<JointEmbedding>(cfg.encoder, data.joints, r);
    if (enc_file[ti]) enc[ti]->load(*enc_file[ti]);
    enc[ti]->set_alpha(enc_alpha[ti]);
  };
  for (int it = 0; it < iters; ++it) {
    for (int ti = 0; ti < 2; ++ti) {
      const MotionType type = ti == 0 ? MotionType::kRotation : MotionType::kTranslation;
      const int step = 1 + 2 * it + ti;
      const std::string name = "it" + std::to_string(it) + "_" + type_key(type);
      const fs::path jf = ck / (name + ".json"), ef = ck / (name + ".encoder");
      if (fs::exists(jf)) {
        StageCheckpoint c = parse_stage_checkpoint(read_file(jf), type, cfg.resolve.range, N, jf.string());
        ann[ti].push_back(std::move(c.joints));
        if (c.alpha) {
          enc_file[ti] = ef;
          enc_alpha[ti] = *c.alpha;
          enc[ti].reset();  // reloaded from this checkpoint when next needed
        }
        ++sum.checkpoints_loaded;
        continue;
      }
      t0 = Clock::now();
      const MotionConfig mc = cfg.motion(type);
      // Targets.
      std::vector<MotionGroup> groups(static_cast<size_t>(N));
      const bool use_encoder = it >= 1;
      if (use_encoder) {
        ensure_encoder(ti);
        const Codes codes = enc[ti]->encode();
        const bool greedy = it >= iters - cfg.iteration.greedy_last;
        Rng r = Rng(cfg.seed).split(kKeySample + 2 * uint64_t(it) + uint64_t(ti));
        for (int32_t s = 0; s < N; ++s) {
          Rng rs = r.split(uint64_t(s));
          groups[size_t(s)] = {s, sample_targets(codes, s, grouping.clusters[size_t(s)], k, greedy,
                                                 cfg.iteration.sampling, cfg.iteration.sampling_temperature, rs)};
        }
      } else {
        for (int32_t s = 0; s < N; ++s) {
          const auto& c = grouping.clusters[size_t(s)];
          groups[size_t(s)] = {s, std::vector<int32_t>(c.begin(), c.begin() + k)};
        }
      }
      // Fit in blocks so progress can be reported.
      std::vector<MotionFit> fits;
      fits.reserve(static_cast<size_t>(N));
      MotionStats fit_stats;
      const int64_t block = std::max<int64_t>(int64_t(2 * num_threads()), 8);
      for (int64_t b = 0; b < N; b += block) {
        const int64_t e = std::min<int64_t>(N, b + block);
        std::vector<MotionFit> f = fit_motion(mj, std::span<const MotionGroup>(groups).subspan(size_t(b), size_t(e - b)), mc, &fit_stats);
        for (auto& x : f) fits.push_back(std::move(x));
        report(type_key(type), it, step, e, 2 * int64_t(N), work[size_t(step)].fit * double(e) / double(N));
      }
      // Encoder training on this iteration's errors (§5.4; it = 0 only with G11).
      StageCheckpoint stage;
      if (it >= 1 || cfg.iteration.train_after_iteration0) {
        report(std::string(type_key(type)) + " encoder", it, step, N, 2 * int64_t(N), work[size_t(step)].fit);
        ensure_encoder(ti);
        std::vector<int32_t> src(static_cast<size_t>(N));
        std::vector<std::vector<int32_t>> tg(static_cast<size_t>(N));
        std::vector<std::vector<float>> er(static_cast<size_t>(N));
        for (int32_t s = 0; s < N; ++s) {
          src[size_t(s)] = s;
          tg[size_t(s)] = groups[size_t(s)].targets;
          for (float l : fits[size_t(s)].pair_loss) er[size_t(s)].push_back(1000.0f * l);
        }
        const double loss = enc[ti]->train(src, tg, er);
        enc[ti]->save(ef);  // atomic and durable (engine/file.h)
        enc_file[ti] = ef;
        enc_alpha[ti] = enc[ti]->alpha();
        stage.alpha = enc_alpha[ti];
        stage.encoder_loss = loss;
      }
      // Validation against the whole cluster (§6.1), axis and pivot fixed.
      std::vector<MotionGroup> vgroups(static_cast<size_t>(N));
      std::vector<Vec3f> axes(static_cast<size_t>(N)), pivots(static_cast<size_t>(N));
      for (int32_t s = 0; s < N; ++s) {
        const auto& c = grouping.clusters[size_t(s)];
        vgroups[size_t(s)] = {s, std::vector<int32_t>(c.begin(), c.begin() + kv)};
        axes[size_t(s)] = fits[size_t(s)].axis_snapped;
        pivots[size_t(s)] = fits[size_t(s)].pivot;
      }
      std::vector<MotionValidation> vals;
      vals.reserve(static_cast<size_t>(N));
      for (int64_t b = 0; b < N; b += block) {
        const size_t e = size_t(std::min<int64_t>(N, b + block)), bb = size_t(b);
        auto v = validate_motion(mj, std::span<const MotionGroup>(vgroups).subspan(bb, e - bb),
                                 std::span<const Vec3f>(axes).subspan(bb, e - bb),
                                 std::span<const Vec3f>(pivots).subspan(bb, e - bb), mc, cfg.resolve.range);
        for (auto& x : v) vals.push_back(std::move(x));
        report(type_key(type), it, step, N + int64_t(e), 2 * int64_t(N),
               work[size_t(step)].fit + work[size_t(step)].encoder + work[size_t(step)].validation * double(e) / double(N));
      }
      stage.joints.resize(static_cast<size_t>(N));
      for (int32_t s = 0; s < N; ++s) {
        TypeAnnotation& x = stage.joints[size_t(s)];
        x.iteration = it;
        x.group_loss = fits[size_t(s)].group_loss;
        x.axis = fits[size_t(s)].axis_snapped;
        x.pivot = fits[size_t(s)].pivot;
        x.group = {s};
        for (int32_t t : groups[size_t(s)].targets) x.group.push_back(t);
        x.values = vals[size_t(s)].values;
        x.errors = vals[size_t(s)].errors;
      }
      const std::string text = stage_checkpoint_json(stage);
      write_file_durable(jf, text);
      // Reload through the reader so a resumed and an uninterrupted run hold identical values.
      ann[ti].push_back(parse_stage_checkpoint(text, type, cfg.resolve.range, N, jf.string()).joints);
      record_time(name, since(t0), fit_stats.pair_epochs + fit_stats.coarse_pair_epochs);
      log(name + " done");
      if (checkpoint_hit()) return sum;
    }
  }

  // ---- resolve (§6.2 - §6.5) and output
  t0 = Clock::now();
  report("resolve", -1, steps - 1, 1, 1, work.empty() ? 0.0 : work.back().total());
  fs::create_directories(out / "shapes");
  std::map<std::string, int> predicted;
  const MotionWeights wr = cfg.motion(MotionType::kRotation).w, wt = cfg.motion(MotionType::kTranslation).w;
  const SmallMotionPrior prior_r{wr.small, wr.small_tau}, prior_t{wt.small, wt.small_tau};
  std::optional<EmbreeDevice> embree;  // for the blocked shares of type_blocked_margin
  if (cfg.resolve.type_blocked_margin > 0) embree.emplace();
  for (size_t si = 0; si < data.shapes.size(); ++si) {
    const Shape& sh = data.shapes[si];
    const int32_t n = int32_t(sh.parts.size());
    std::vector<TypeAnnotation> rsel(static_cast<size_t>(n)), tsel(static_cast<size_t>(n));
    std::vector<JointDecision> dec(static_cast<size_t>(n));
    std::vector<PartStaticInput> sin(static_cast<size_t>(n));
    std::vector<double> diag(static_cast<size_t>(n));
    std::vector<char> symmetric(static_cast<size_t>(n), 0);
    std::vector<JointTrust> trust(static_cast<size_t>(n));
    std::vector<std::array<double, 2>> blocked(static_cast<size_t>(n), {0.0, 0.0});  // rotation, translation
    const Rng mr = Rng(cfg.seed).split(kKeyMeasure).split(shape_stream(sh.id));
    for (int32_t p = 0; p < n; ++p) {
      const int32_t jg = sh.first_joint + p;
      std::vector<TypeAnnotation> rot, tra;
      for (int it = 0; it < iters; ++it) {
        rot.push_back(ann[0][size_t(it)][size_t(jg)]);
        tra.push_back(ann[1][size_t(it)][size_t(jg)]);
      }
      rsel[size_t(p)] = choose_iteration(rot, cfg.resolve.first_iteration, cfg.resolve.iteration_choice);
      tsel[size_t(p)] = choose_iteration(tra, cfg.resolve.first_iteration, cfg.resolve.iteration_choice);
      dec[size_t(p)] = choose_type(rsel[size_t(p)], tsel[size_t(p)], cfg.resolve, prior_r, prior_t);
      const Joint& J = data.joints[size_t(jg)];
      // The symmetry axis serves a hinge, or the blocked share of the hinge hypothesis.
      const bool sym_used = cfg.resolve.symmetric_hinge_axis && (embree || dec[size_t(p)].type == MotionType::kRotation);
      const int sym = sym_used ? symmetry_axis(J.mov_pc, J.mov_box) : -1;
      if (embree) {
        // A symmetric part turns in place about its symmetry axis (set below if it stays a hinge).
        const TriangleBvh bvh(*embree, joint_obstacles(sh, J));
        const TypeAnnotation &r = rsel[size_t(p)], &t = tsel[size_t(p)];
        const Vec3f ra = sym >= 0 ? Vec3f(J.mov_box.R.col(sym).normalized()) : r.axis, rp = sym >= 0 ? J.mov_box.c : r.pivot;
        blocked[size_t(p)] = {
            range_blocked_fraction(bvh, J, MotionType::kRotation, ra, rp, r.range.lo, r.range.hi),
            range_blocked_fraction(bvh, J, MotionType::kTranslation, t.axis, t.pivot, t.range.lo, t.range.hi)};
        prefer_unblocked(dec[size_t(p)], blocked[size_t(p)][0], blocked[size_t(p)][1], cfg.resolve.type_blocked_margin);
      }
      if (dec[size_t(p)].type == MotionType::kRotation) {
        if (sym >= 0) {
          rsel[size_t(p)].axis = J.mov_box.R.col(sym).normalized();
          rsel[size_t(p)].pivot = J.mov_box.c;
          symmetric[size_t(p)] = true;
        }
      }
      trust[size_t(p)] = joint_trust(rot, tra, dec[size_t(p)], symmetric[size_t(p)], prior_r, prior_t,
                                     cfg.resolve.trust_fit_scale);
      const auto [sigma, dg] = part_measures(sh.parts[size_t(p)].mesh, cfg.resolve.sigma_samples, mr.split(uint64_t(p)));
      sin[size_t(p)] = {J.mov_part_indices, J.base_part_indices.empty() ? -1 : J.base_part_indices[0],
                        dec[size_t(p)].confidence, sigma, sh.parts[size_t(p)].area, sh.parts[size_t(p)].is_root};
      diag[size_t(p)] = dg;
    }
    const std::vector<PartStaticDecision> st = decide_static(sin, cfg.resolve);
    ShapeResult res{sh.id, sh.category, sh.up_rotation, {}};
    for (int32_t p = 0; p < n; ++p) {
      const Part& part = sh.parts[size_t(p)];
      const Joint& J = data.joints[size_t(sh.first_joint + p)];
      const JointDecision& d = dec[size_t(p)];
      const TypeAnnotation& c = d.chosen();
      PartResult r;
      r.mobility_index = part.mobility_index;
      r.filtered_index = p;
      r.name = part.name;
      r.type = st[size_t(p)].is_static ? MotionType::kStatic : d.type;
      r.motion = d.type;
      ++predicted[std::string(motion_name(r.type))];
      r.axis = c.axis.cast<double>();
      r.origin = c.pivot.cast<double>();
      r.origin_used = d.type == MotionType::kRotation;
      r.symmetry_axis = symmetric[size_t(p)];
      r.lo = c.range.lo, r.hi = c.range.hi;
      for (int32_t m : J.mov_part_indices) r.moving_group.push_back(sh.parts[size_t(m)].mobility_index);
      for (int32_t b : J.base_part_indices) r.base.push_back(sh.parts[size_t(b)].mobility_index);
      r.confidence = {rsel[size_t(p)].range.confidence, tsel[size_t(p)].range.confidence, d.confidence,
                      st[size_t(p)].c_mov, st[size_t(p)].c_base};
      const JointTrust& t = trust[size_t(p)];
      r.trust = {t.value, t.agreement, t.margin, t.fit};
      r.chosen_rotation = rsel[size_t(p)].iteration, r.chosen_translation = tsel[size_t(p)].iteration;
      r.group = c.group;
      r.n_valid = c.range.n_valid, r.n_bins = c.range.n_bins;
      r.root = part.is_root;
      r.sigma = sin[size_t(p)].sigma, r.part_diag = diag[size_t(p)];
      const GroundTruth& g = part.gt;
      r.pose_offset = g.pose_offset;
      r.gt = {g.type, g.axis, g.center, g.min, g.max, g.rebased_min(), g.rebased_max()};
      if (embree) r.blocked = blocked[size_t(p)];
      res.parts.push_back(std::move(r));
    }
    write_file_durable(out / "shapes" / (sh.id + ".json"), shape_result_json(res));
  }
  record_time("resolve", since(t0));

  // ---- run.json
  json drops = json::array();
  std::map<std::string, int> drop_counts;
  for (const Drop& d : data.drops) {
    drops.push_back({{"shape", d.shape_id}, {"part", d.part}, {"reason", std::string(to_string(d.reason))},
                     {"detail", d.detail}});
    ++drop_counts[std::string(to_string(d.reason))];
  }
  std::map<std::string, int> gt_counts;
  for (const Joint& j : data.joints) ++gt_counts[std::string(motion_name(j.gt.type))];
  sum.stages = stages_of(timing);
  json seconds = json::object();
  for (const StageTime& t : sum.stages) seconds[t.stage] = t.seconds;
  const double total = total_seconds(sum.stages);
  json run = {{"format", kFormat},
              {"versions", {{"ukmd", kVersion}, {"run_format", kFormat}}},
              {"input", this_run.input.string()},
              {"category", data.category},
              {"seed", cfg.seed},
              {"threads", num_threads()},
              {"config", run_config_to_json(cfg)},
              {"counts",
               {{"folders", data.stats.folders}, {"shapes", sum.shapes}, {"parts", sum.parts}, {"joints", N},
                {"gt", gt_counts}, {"predicted", predicted}}},
              {"drops", drops},
              {"drop_counts", drop_counts},
              {"grouping_pair_epochs", grouping.epochs},
              {"checkpoints", {{"written", sum.checkpoints_written}, {"loaded", sum.checkpoints_loaded}}},
              {"timing_seconds", seconds},
              {"stages", stages_json(sum.stages)},
              {"timing_total_seconds", total}};
  write_file_durable(out / "run.json", run.dump(1));
  sum.completed = true;
  sum.seconds = since(t_start);
  return sum;
}

}  // namespace ukmd::pipeline
