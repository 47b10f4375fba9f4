// Whole-category driver (run.h).
#include "ukmd/pipeline/run/run.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <optional>
#include <span>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "ukmd/engine/box.h"
#include "ukmd/engine/bytes.h"
#include "ukmd/engine/file.h"
#include "ukmd/engine/mesh.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/sampling.h"
#include "ukmd/pipeline/run/checkpoint.h"
#include "ukmd/pipeline/motion/clearance.h"
#include "ukmd/pipeline/load/dataset.h"
#include "ukmd/pipeline/grouping/embedding.h"
#include "ukmd/pipeline/grouping/grouping.h"
#include "ukmd/pipeline/motion/motion.h"
#include "ukmd/pipeline/motion/motion_joint.h"
#include "ukmd/pipeline/resolve/resolve.h"
#include "ukmd/pipeline/output/shape_result.h"
#include "ukmd/pipeline/resolve/contact_pivot.h"
#include "ukmd/pipeline/resolve/symmetry.h"

namespace ukmd::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr const char* kVersion = "0.1.0";
constexpr int kFormat = 1;

// Stream keys of Rng(seed).split(key), one per random stage.
constexpr uint64_t kKeyEncoder = 0x656e63;  // + type
constexpr uint64_t kKeySample = 0x73616d;   // + 2 it + type
constexpr uint64_t kKeyMeasure = 0x6d6561;  // per shape: sigma and diagonal samples

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string read_file(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  if (!f) throw InputError("[pipeline] cannot read " + p.string());
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Errors' prefix for the results that ranks exchange (one build on every rank: ByteWriter's
// native layout).
constexpr const char* kShareSource = "[pipeline] work share result";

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
    if (!s.is_number() || !e.is_number_integer()) continue;
    StageTime st{it.key(), s.get<double>(), e.get<int64_t>(), {}};
    if (t.is_object() && t.contains("parts") && t["parts"].is_object())
      for (auto p = t["parts"].begin(); p != t["parts"].end(); ++p)
        if (p.value().is_number()) st.parts.emplace_back(p.key(), p.value().get<double>());
    out.push_back(std::move(st));
  }
  return out;
}

double total_seconds(std::span<const StageTime> stages) {
  double total = 0;
  for (const StageTime& t : stages) total += t.seconds;
  return total;
}

json parts_json(const StageTime& t) {
  json p = json::object();
  for (const auto& [name, s] : t.parts) p[name] = s;
  return p;
}

json stages_json(std::span<const StageTime> stages) {
  const double total = total_seconds(stages);
  json out = json::array();
  for (const StageTime& t : stages) {
    json row = {{"stage", t.stage},
                {"seconds", t.seconds},
                {"share", total > 0 ? t.seconds / total : 0.0},
                {"pair_epochs", t.pair_epochs},
                {"pair_epochs_per_second", t.seconds > 0 ? double(t.pair_epochs) / t.seconds : 0.0}};
    if (!t.parts.empty()) row["parts"] = parts_json(t);
    out.push_back(std::move(row));
  }
  return out;
}

}  // namespace

std::string stage_table(std::span<const StageTime> stages) {
  const double total = total_seconds(stages);
  std::string out =
      fmt::format("{:<18} {:>9} {:>6} {:>14} {:>14}\n", "stage", "seconds", "share", "pair-epochs", "pair-epochs/s");
  for (const StageTime& t : stages) {
    out += fmt::format("{:<18} {:>9.1f} {:>5.1f}% {:>14} {:>14.0f}\n", t.stage, t.seconds,
                       total > 0 ? 100.0 * t.seconds / total : 0.0, t.pair_epochs,
                       t.seconds > 0 ? double(t.pair_epochs) / t.seconds : 0.0);
    std::string line;
    for (const auto& [name, s] : t.parts) line += fmt::format("{}{} {:.1f} s", line.empty() ? "  " : ", ", name, s);
    if (!line.empty()) out += line + "\n";
  }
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

namespace {

// What every stage of one run shares: the folders, the configuration and options, and the
// bookkeeping of stage times, progress and checkpoints.
struct RunContext {
  RunContext(const fs::path& out_, const RunConfig& cfg_, const RunOptions& opt_, RunSummary& sum_)
      : out(out_),
        ck(out_ / "checkpoints"),
        cfg(cfg_),
        opt(opt_),
        sum(sum_),
        steps(1 + 2 * cfg_.iteration.iterations) {}
  const fs::path out, ck;
  const RunConfig& cfg;
  const RunOptions& opt;
  RunSummary& sum;
  const int steps;             // load and grouping, then one per iteration and type
  std::vector<StepWork> work;  // per step (run_step_work), set once the joint count is known
  nlohmann::ordered_json timing = nlohmann::ordered_json::object();  // stage times, run order

  void log(const std::string& s) const {
    if (opt.log) opt.log(s);
  }
  // The stage times of earlier sessions of a resumed run.
  void load_timing() {
    if (!fs::exists(ck / "timing.json")) return;
    for (const StageTime& t : stages_of(nlohmann::ordered_json::parse(read_file(ck / "timing.json"), nullptr, false)))
      record_time(t.stage, t.seconds, t.pair_epochs, -1, t.parts, false);
  }
  // comm: seconds spent in the ranks' gathers (waiting for the slowest included).
  void record_time(const std::string& stage, double s, int64_t pair_epochs = 0, double comm = -1,
                   const std::vector<std::pair<std::string, double>>& parts = {}, bool write = true) {
    timing[stage] = {{"seconds", s}, {"pair_epochs", pair_epochs}};
    if (comm >= 0) timing[stage]["comm_seconds"] = comm;
    for (const auto& [name, p] : parts) timing[stage]["parts"][name] = p;
    if (write && opt.share.root()) write_file_durable(ck / "timing.json", timing.dump(1));
  }
  // All ranks' bytes (WorkShare::gather), the time it took added to `comm`.
  std::vector<std::string> gather(std::string_view mine, double& comm) const {
    const auto t0 = Clock::now();
    std::vector<std::string> all = opt.share.gather(mine);
    comm += since(t0);
    return all;
  }
  // Progress: steps weighted by their expected work. done / total count pairs or groups;
  // `within` is the work of `step` already done, in run_step_work's units (default: that
  // share of the step's fit work).
  void report(const std::string& stage, int it, int step, int64_t done, int64_t total, double within = -1) const {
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
  }
  // Counts a written checkpoint; true when the stop-after test hook says stop.
  bool checkpoint_hit() {
    ++sum.checkpoints_written;
    return opt.stop_after_checkpoints >= 0 && sum.checkpoints_written >= opt.stop_after_checkpoints;
  }

 private:
  double fraction(int step, double within) const {
    double total = 0, before = 0;
    for (size_t i = 0; i < work.size(); ++i) total += work[i].total(), before += int(i) < step ? work[i].total() : 0.0;
    if (total <= 0) return 0.0;
    return std::clamp((before + within) / total, 0.0, 1.0);
  }
};

// A resumed run: the checkpoint's input and every key that the configuration visitor does not
// declare changeable on resume (Resume, run_config.h) must match.
void check_resume(const RunContext& rc, const RunCheckpoint& this_run) {
  const fs::path& out = rc.out;
  // The checkpoint is read back through the current reader: a key added since it was written
  // takes the value that run had (run_config.h apply_keys_absent_from).
  const fs::path cf = rc.ck / "config.json";
  const RunCheckpoint was = parse_run_checkpoint(read_file(cf), cf.string());
  bool changeable_changed = false;
  std::string fixed;
  for (const ConfigDifference& d : config_differences(was.config, rc.cfg)) {
    if (d.may_change_on_resume) changeable_changed = true;
    else fixed += (fixed.empty() ? "" : ", ") + d.key + " " + d.was + " -> " + d.now;
  }
  if (was.input != this_run.input)
    throw OutputExists("[pipeline] --resume: the input differs from the checkpointed run in " + out.string() + " (" +
                       was.input.string() + ")");
  if (!fixed.empty())
    throw OutputExists("[pipeline] --resume: the configuration differs from the checkpointed run in " + out.string() +
                       " in keys that only a new run may change: " + fixed);
  if (changeable_changed) {
    rc.log("resolve settings differ from the checkpointed run: resolving the stored fits again");
    if (rc.opt.share.root()) write_file_durable(cf, run_checkpoint_json(this_run));
  }
}

// The output folder policy: a folder that holds a run is refused unless resuming or forced;
// a resumed run must have the checkpoint's input and every key but the resolve keys.
void prepare_output(const RunContext& rc, const RunCheckpoint& this_run) {
  const fs::path &out = rc.out, &ck = rc.ck;
  const bool has_run = fs::exists(ck / "config.json") || fs::exists(out / "run.json") || fs::exists(out / "shapes");
  if (has_run && !rc.opt.resume && !rc.opt.force)
    throw OutputExists("[pipeline] " + out.string() + " already holds a run (use --resume or --force)");
  const bool resume_check = rc.opt.resume && fs::exists(ck / "config.json");
  // Every rank has looked before rank 0 changes anything, and waits until it has.
  rc.opt.share.barrier();
  if (rc.opt.force && !rc.opt.resume && rc.opt.share.root()) {
    fs::remove_all(ck);
    fs::remove_all(out / "shapes");
    fs::remove(out / "run.json");
  }
  if (resume_check) check_resume(rc, this_run);
  rc.opt.share.barrier();
}

// §1 - §2: the category's shapes and joints. Only now does `out` become a run: input that
// does not load leaves nothing behind.
Dataset load_stage(RunContext& rc, const fs::path& input, const RunCheckpoint& this_run) {
  const auto t0 = Clock::now();
  rc.report("load", -1, 0, 0, 1);
  Dataset data = load_run_dataset(input, rc.cfg);
  if (data.joints.size() < 2)
    throw InputError("[pipeline] " + input.string() + ": the category has fewer than 2 joints");
  if (rc.opt.share.root()) {
    fs::create_directories(rc.ck);
    if (!fs::exists(rc.ck / "config.json")) write_file_durable(rc.ck / "config.json", run_checkpoint_json(this_run));
  }
  rc.record_time("load", since(t0));
  RunSummary& sum = rc.sum;
  sum.shapes = int(data.shapes.size());
  sum.joints = int(data.joints.size());
  for (const Shape& s : data.shapes) sum.parts += int(s.parts.size());
  rc.log("loaded " + std::to_string(sum.shapes) + " shapes, " + std::to_string(sum.joints) + " joints, " +
         std::to_string(data.drops.size()) + " drops");
  rc.work = run_step_work(rc.cfg, sum.joints);
  return data;
}

// §3, or its checkpoint. nullopt: stopped by the test hook after writing the checkpoint.
std::optional<Grouping> grouping_stage(RunContext& rc, const Dataset& data, int cluster) {
  const int32_t N = int32_t(data.joints.size());
  const fs::path gf = rc.ck / "grouping.json";
  if (fs::exists(gf)) {
    ++rc.sum.checkpoints_loaded;
    return parse_grouping_checkpoint(read_file(gf), N, gf.string());
  }
  const auto t0 = Clock::now();
  GroupingConfig gc = rc.cfg.grouping;
  gc.cluster_size = cluster;
  double comm = 0;
  // Each rank aligns its share of `pairs`; every rank gets all values, in pair order. Progress
  // is the share of the whole that this rank stands for.
  const auto align = [&](const GroupingConfig& c, std::span<const int64_t> pairs, int64_t* epochs) {
    const auto total = int64_t(pairs.size());
    const auto [b, e] = rc.opt.share.range(total);
    int64_t mine_epochs = 0;
    const std::vector<double> mine = grouping_distances(
        data.joints, c, pairs.subspan(size_t(b), size_t(e - b)), &mine_epochs,
        [&](int64_t d, int64_t t) { rc.report("grouping", -1, 0, t > 0 ? d * total / t : total, total); });
    ByteWriter out;
    out.put(mine_epochs);
    out.put_vec(mine);
    std::vector<double> all;
    for (const std::string& r : rc.gather(out.bytes, comm)) {
      ByteReader in{r, kShareSource};
      *epochs += in.get<int64_t>("the grouping's pair-epochs");
      const std::vector<double> d = in.get_vec<double>("the grouping's distances");
      all.insert(all.end(), d.begin(), d.end());
    }
    return all;
  };
  Grouping g = group_joints(N, gc, align);
  if (grouping_prunes(gc, N))
    rc.log("grouping: pair pruning, " + std::to_string(gc.candidates) + " candidates per joint after the coarse pass");
  if (rc.opt.share.root()) write_file_durable(gf, grouping_checkpoint_json(g));
  rc.record_time("grouping", since(t0), g.epochs, rc.opt.share.size > 1 ? comm : -1.0);
  rc.log("grouping done (" + std::to_string(g.epochs) + " pair-epochs)");
  if (rc.checkpoint_hit()) return std::nullopt;
  return g;
}

// The iterations' state (index 0 rotation, 1 translation): every stage's annotations, and
// each type's encoder, built on first use and loaded from its last checkpoint.
struct MotionState {
  std::vector<std::vector<TypeAnnotation>> ann[2];  // [type][it][joint]
  std::unique_ptr<JointEmbedding> enc[2];
  std::optional<fs::path> enc_file[2];
  double enc_alpha[2] = {1.0, 1.0};
  PreAlignCache prealign;  // every stage's target pre-alignments (recomputed on resume)

  JointEmbedding& encoder(int ti, const RunConfig& cfg, std::span<const Joint> joints) {
    if (!enc[ti]) {
      Rng r = Rng(cfg.seed).split(kKeyEncoder + uint64_t(ti));
      enc[ti] = std::make_unique<JointEmbedding>(cfg.encoder, joints, r);
      if (enc_file[ti]) enc[ti]->load(*enc_file[ti]);
      enc[ti]->set_alpha(enc_alpha[ti]);
    }
    return *enc[ti];
  }
};

// One motion stage: which joints, iteration, type and step, and the sizes it uses.
struct StageId {
  int it = 0, ti = 0, step = 0;
  MotionType type = MotionType::kRotation;
  std::string name;   // it<it>_<type>
  int k = 0, kv = 0;  // targets per fit, validation targets
};

// §4.1 / §5.3: the k nearest cluster members at it = 0, then targets sampled by the encoder.
std::vector<MotionGroup> stage_targets(const RunConfig& cfg, const Dataset& data, const Grouping& grouping,
                                       MotionState& ms, const StageId& s) {
  const int32_t N = int32_t(data.joints.size());
  std::vector<MotionGroup> groups(static_cast<size_t>(N));
  if (s.it == 0) {
    for (int32_t j = 0; j < N; ++j) {
      const auto& c = grouping.clusters[size_t(j)];
      groups[size_t(j)] = {j, std::vector<int32_t>(c.begin(), c.begin() + s.k)};
    }
    return groups;
  }
  const Codes codes = ms.encoder(s.ti, cfg, data.joints).encode();
  const bool greedy = s.it >= cfg.iteration.iterations - cfg.iteration.greedy_last;
  Rng r = Rng(cfg.seed).split(kKeySample + 2 * uint64_t(s.it) + uint64_t(s.ti));
  for (int32_t j = 0; j < N; ++j) {
    Rng rs = r.split(uint64_t(j));
    groups[size_t(j)] = {j, sample_targets(codes, j, grouping.clusters[size_t(j)], s.k, greedy, cfg.iteration.sampling,
                                           cfg.iteration.sampling_temperature, rs)};
  }
  return groups;
}

// Blocks of at least 8 joints (2 per thread), so that progress can be reported between them.
int64_t progress_block() { return std::max<int64_t>(int64_t(2 * num_threads()), 8); }

// What a motion stage keeps of one joint's fit and validation (what ranks exchange).
struct JointOutcome {
  double group_loss = 0;
  Vec3f axis = Vec3f::UnitY(), pivot = Vec3f::Zero();                   // snapped axis, pivot
  std::vector<float> pair_loss, values, errors, local, reconstruction;  // per target; per member
};

// An earlier iteration's annotation of joint j that validated the same motion as `o`: the
// same axis bits and, for a hinge, the same pivot bits (a slider validates about its box
// centre), with all kv members recorded. Validation is a function of the source, its cluster
// members, the axis and the pivot alone, so its values and errors are those this one would
// give; box-held slider axes repeat from one iteration to the next.
const TypeAnnotation* earlier_validation(std::span<const std::vector<TypeAnnotation>> earlier, int32_t j,
                                         const JointOutcome& o, MotionType type, int kv) {
  auto same = [](const Vec3f& a, const Vec3f& b) { return std::memcmp(a.data(), b.data(), sizeof(float) * 3) == 0; };
  for (const std::vector<TypeAnnotation>& it : earlier) {
    const TypeAnnotation& a = it[size_t(j)];
    const size_t n = size_t(kv);
    if (same(a.axis, o.axis) && (type == MotionType::kTranslation || same(a.pivot, o.pivot)) && a.errors.size() == n &&
        a.values.size() == n && a.local.size() == n && a.reconstruction.size() == n)
      return &a;
  }
  return nullptr;
}

// §4 and §6.1 for the groups [b, e) of this rank: each fit, then its validation with axis and
// pivot held against the first kv members of its cluster (taken from an earlier iteration of
// this type that validated the same motion, `earlier`). Progress counts this rank's share as
// the fraction of the whole stage that it stands for.
std::vector<JointOutcome> fit_and_validate(const RunContext& rc, std::span<const MotionJoint> mj,
                                           const Grouping& grouping, std::span<const MotionGroup> groups,
                                           const MotionConfig& mc, const StageId& s,
                                           std::span<const std::vector<TypeAnnotation>> earlier, MotionStats& stats,
                                           PreAlignCache& cache, double& fit_s, double& validation_s) {
  const auto t0 = Clock::now();
  const int64_t n = int64_t(groups.size()), N = int64_t(grouping.clusters.size()), block = progress_block();
  const StepWork& w = rc.work[size_t(s.step)];
  std::vector<JointOutcome> out(static_cast<size_t>(n));
  for (int64_t b = 0; b < n; b += block) {
    const int64_t e = std::min<int64_t>(n, b + block);
    const std::vector<MotionFit> f = fit_motion(mj, groups.subspan(size_t(b), size_t(e - b)), mc, &stats, &cache);
    for (int64_t i = b; i < e; ++i) {
      JointOutcome& o = out[size_t(i)];
      const MotionFit& x = f[size_t(i - b)];
      o.group_loss = x.group_loss, o.axis = x.axis_snapped, o.pivot = x.pivot, o.pair_loss = x.pair_loss;
    }
    rc.report(type_key(s.type), s.it, s.step, e * N / n, 2 * N, w.fit * double(e) / double(n));
  }
  fit_s = since(t0);
  const auto t1 = Clock::now();
  for (int64_t b = 0; b < n; b += block) {
    const int64_t e = std::min<int64_t>(n, b + block);
    std::vector<MotionGroup> vg;
    std::vector<Vec3f> axes, pivots;
    std::vector<int64_t> todo;
    for (int64_t i = b; i < e; ++i) {
      const int32_t j = groups[size_t(i)].source;
      JointOutcome& o = out[size_t(i)];
      if (const TypeAnnotation* a = earlier_validation(earlier, j, o, s.type, s.kv)) {
        o.values = a->values, o.errors = a->errors, o.local = a->local, o.reconstruction = a->reconstruction;
        continue;
      }
      const auto& c = grouping.clusters[size_t(j)];
      vg.push_back({j, std::vector<int32_t>(c.begin(), c.begin() + s.kv)});
      axes.push_back(o.axis), pivots.push_back(o.pivot);
      todo.push_back(i);
    }
    const std::vector<MotionValidation> v =
        vg.empty() ? std::vector<MotionValidation>{} : validate_motion(mj, vg, axes, pivots, mc, rc.cfg.resolve.range);
    for (size_t q = 0; q < todo.size(); ++q) {
      const MotionValidation& x = v[q];
      JointOutcome& o = out[size_t(todo[q])];
      o.values = x.values, o.errors = x.errors, o.local = x.local, o.reconstruction = x.reconstruction;
    }
    rc.report(type_key(s.type), s.it, s.step, N + e * N / n, 2 * N, w.fit + w.validation * double(e) / double(n));
  }
  validation_s = since(t1);
  return out;
}

// Every rank's outcomes, in joint order, and the pair-epochs of all ranks' fits.
std::vector<JointOutcome> gather_outcomes(const RunContext& rc, const std::vector<JointOutcome>& mine,
                                          MotionStats& stats, double& comm) {
  ByteWriter b;
  b.put(stats.pair_epochs), b.put(stats.coarse_pair_epochs);
  b.put<uint64_t>(mine.size());
  for (const JointOutcome& o : mine) {
    b.put(o.group_loss);
    for (int d = 0; d < 3; ++d) b.put(o.axis[d]);
    for (int d = 0; d < 3; ++d) b.put(o.pivot[d]);
    b.put_vec(o.pair_loss), b.put_vec(o.values), b.put_vec(o.errors), b.put_vec(o.local), b.put_vec(o.reconstruction);
  }
  std::vector<JointOutcome> all;
  stats.pair_epochs = stats.coarse_pair_epochs = 0;
  for (const std::string& r : rc.gather(b.bytes, comm)) {
    ByteReader in{r, kShareSource};
    stats.pair_epochs += in.get<int64_t>("the pair-epochs");
    stats.coarse_pair_epochs += in.get<int64_t>("the coarse pair-epochs");
    const auto n = in.get<uint64_t>("the outcome count");
    for (uint64_t i = 0; i < n; ++i) {
      JointOutcome o;
      o.group_loss = in.get<double>("an outcome");
      for (int d = 0; d < 3; ++d) o.axis[d] = in.get<float>("an outcome");
      for (int d = 0; d < 3; ++d) o.pivot[d] = in.get<float>("an outcome");
      o.pair_loss = in.get_vec<float>("an outcome"), o.values = in.get_vec<float>("an outcome");
      o.errors = in.get_vec<float>("an outcome"), o.local = in.get_vec<float>("an outcome");
      o.reconstruction = in.get_vec<float>("an outcome");
      all.push_back(std::move(o));
    }
  }
  return all;
}

// §5.4: the encoder of this type trained on this stage's errors (from it = 1; at it = 0 only
// with G11), saved beside the stage's checkpoint. Every rank trains the same encoder (same
// inputs and seeds, so the same bits), which costs no exchange.
void stage_encoder(const RunContext& rc, const Dataset& data, MotionState& ms, std::span<const MotionGroup> groups,
                   std::span<const JointOutcome> fits, const StageId& s, StageCheckpoint& stage) {
  if (s.it < 1 && !rc.cfg.iteration.train_after_iteration0) return;
  const int32_t N = int32_t(groups.size());
  const StepWork& w = rc.work[size_t(s.step)];
  rc.report(std::string(type_key(s.type)) + " encoder", s.it, s.step, 2 * int64_t(N), 2 * int64_t(N),
            w.fit + w.validation);
  JointEmbedding& enc = ms.encoder(s.ti, rc.cfg, data.joints);
  std::vector<int32_t> src(static_cast<size_t>(N));
  std::vector<std::vector<int32_t>> tg(static_cast<size_t>(N));
  std::vector<std::vector<float>> er(static_cast<size_t>(N));
  for (int32_t j = 0; j < N; ++j) {
    src[size_t(j)] = j;
    tg[size_t(j)] = groups[size_t(j)].targets;
    for (float l : fits[size_t(j)].pair_loss) er[size_t(j)].push_back(1000.0f * l);
  }
  const double loss = enc.train(src, tg, er);
  const fs::path ef = rc.ck / (s.name + ".encoder");
  if (rc.opt.share.root()) enc.save(ef);  // atomic and durable (engine/file.h)
  ms.enc_file[s.ti] = ef;
  ms.enc_alpha[s.ti] = enc.alpha();
  stage.alpha = ms.enc_alpha[s.ti];
  stage.encoder_loss = loss;
}

// One stage it<it>_<type> (§4, §5.4, §6.1): its checkpoint when there is one, else targets,
// this rank's fits and validations, the gathered outcomes, encoder training, written as the
// checkpoint. False: stopped by the test hook.
bool motion_stage(RunContext& rc, const Dataset& data, const Grouping& grouping, std::span<const MotionJoint> mj,
                  MotionState& ms, const StageId& s) {
  const int32_t N = int32_t(data.joints.size());
  const fs::path jf = rc.ck / (s.name + ".json");
  if (fs::exists(jf)) {
    StageCheckpoint c = parse_stage_checkpoint(read_file(jf), s.type, rc.cfg.resolve.range, N, jf.string());
    ms.ann[s.ti].push_back(std::move(c.joints));
    if (c.alpha) {
      ms.enc_file[s.ti] = rc.ck / (s.name + ".encoder");
      ms.enc_alpha[s.ti] = *c.alpha;
      ms.enc[s.ti].reset();  // reloaded from this checkpoint when next needed
    }
    ++rc.sum.checkpoints_loaded;
    return true;
  }
  const auto t0 = Clock::now();
  const MotionConfig mc = rc.cfg.motion(s.type);
  const std::vector<MotionGroup> groups = stage_targets(rc.cfg, data, grouping, ms, s);
  const auto [b, e] = rc.opt.share.range(N);
  MotionStats stats;
  double comm = 0, fit_s = 0, validation_s = 0;
  const std::vector<JointOutcome> all =
      gather_outcomes(rc,
                      fit_and_validate(rc, mj, grouping, std::span(groups).subspan(size_t(b), size_t(e - b)), mc, s,
                                       ms.ann[s.ti], stats, ms.prealign, fit_s, validation_s),
                      stats, comm);
  StageCheckpoint stage;
  const auto te = Clock::now();
  stage_encoder(rc, data, ms, groups, all, s, stage);
  const double encoder_s = since(te);
  stage.joints.resize(static_cast<size_t>(N));
  for (int32_t j = 0; j < N; ++j) {
    TypeAnnotation& x = stage.joints[size_t(j)];
    const JointOutcome& o = all[size_t(j)];
    x.iteration = s.it;
    x.group_loss = o.group_loss, x.axis = o.axis, x.pivot = o.pivot;
    x.group = {j};
    for (int32_t t : groups[size_t(j)].targets) x.group.push_back(t);
    x.values = o.values, x.errors = o.errors, x.local = o.local, x.reconstruction = o.reconstruction;
  }
  const std::string text = stage_checkpoint_json(stage);
  if (rc.opt.share.root()) write_file_durable(jf, text);
  // Reload through the reader so a resumed and an uninterrupted run hold identical values.
  ms.ann[s.ti].push_back(parse_stage_checkpoint(text, s.type, rc.cfg.resolve.range, N, jf.string()).joints);
  rc.record_time(s.name, since(t0), stats.pair_epochs + stats.coarse_pair_epochs, rc.opt.share.size > 1 ? comm : -1.0,
                 {{"pre-align", stats.prealign_seconds},
                  {"fit", fit_s - stats.prealign_seconds},
                  {"validation", validation_s},
                  {"encoder", encoder_s}});
  rc.log(s.name + " done");
  return !rc.checkpoint_hit();
}

// What resolution needs beside the annotations: the motion joints the fits ran on (one per
// data.joints entry, for their boxes), the type priors of both types (type_prior) and, for
// type_blocked_margin and range_clearance, an Embree device.
struct ResolveContext {
  const RunConfig& cfg;
  const MotionState& ms;
  std::span<const MotionJoint> motion;
  TypePrior prior_r, prior_t;
  EmbreeDevice* embree = nullptr;
};

// §6.2 - §6.4 for one part's joint. Filled in place and never moved: `dec` points into
// rsel and tsel.
struct PartChoice {
  PartChoice() = default;
  PartChoice(const PartChoice&) = delete;
  PartChoice& operator=(const PartChoice&) = delete;
  TypeAnnotation rsel, tsel;  // the chosen iteration of each type
  JointDecision dec;
  bool symmetric = false;
  bool contact_pivot = false;                       // rsel's pivot from the contacts (contact_pivot.h)
  bool contact_axis = false;                        // rsel's axis the box axis along the contacts (contact_pivot.h)
  std::array<bool, 2> frame_axis = {false, false};  // rsel's, tsel's axis moved onto a frame axis
  SliderTurn slider_turn = SliderTurn::kNone;       // a slider typed hinge, and why
  JointTrust trust;
  std::array<double, 2> blocked = {0.0, 0.0};  // rotation, translation
  PartStaticInput static_input;
  double diag = 0;
};

void choose_part(const ResolveContext& x, const Shape& sh, const Joint& J, int32_t p, const Rng& mr, PartChoice& c) {
  const RunConfig& cfg = x.cfg;
  const int32_t jg = sh.first_joint + p;
  std::vector<TypeAnnotation> rot, tra;
  for (int it = 0; it < cfg.iteration.iterations; ++it) {
    rot.push_back(x.ms.ann[0][size_t(it)][size_t(jg)]);
    tra.push_back(x.ms.ann[1][size_t(it)][size_t(jg)]);
  }
  c.dec = choose_joint(rot, tra, cfg.resolve, x.prior_r, x.prior_t);
  c.rsel = *c.dec.rotation, c.tsel = *c.dec.translation;
  c.dec.rotation = &c.rsel, c.dec.translation = &c.tsel;
  // The symmetry axis serves a hinge, a slider that turns instead (slider_turn), and the
  // blocked share of the hinge hypothesis.
  const bool with_blocked = x.embree && cfg.resolve.type_blocked_margin > 0;
  int sym = cfg.resolve.symmetric_hinge_axis ? symmetry_axis(J.mov_pc, J.mov_box) : -1;
  if (sym < 0 && cfg.resolve.symmetric_hinge_axis && cfg.resolve.nfold_symmetric_axis)
    sym = nfold_symmetry_axis(J.mov_pc, J.mov_box);
  c.slider_turn = slider_turn(c.dec, J.mov_box, sym, cfg.resolve);
  if (c.slider_turn != SliderTurn::kNone) c.dec.type = MotionType::kRotation;
  // A symmetric part keeps its box centre (below); any other hinge may take the box axis along
  // its contacts, and their centroid.
  if (sym < 0 && cfg.resolve.contact_axis_elongation > 0)
    if (const auto ca = contact_axis(J, c.rsel.axis, cfg.resolve.contact_axis_elongation)) {
      c.rsel.axis = *ca;
      c.contact_axis = true;
    }
  if (sym < 0 && cfg.resolve.contact_pivot_spread > 0)
    if (const auto cp = contact_pivot(J, c.rsel.axis, cfg.resolve.contact_pivot_spread)) {
      c.rsel.pivot = *cp;
      c.contact_pivot = true;
    }
  // The rest of the shape, built on first use (not for a part that needs no clearance).
  std::optional<TriangleBvh> bvh;
  const auto obstacles = [&]() -> const TriangleBvh& {
    if (!bvh) bvh.emplace(*x.embree, joint_obstacles(sh, J));
    return *bvh;
  };
  if (with_blocked) {
    // A symmetric part turns in place about its symmetry axis (set below if it stays a hinge).
    const Vec3f ra = sym >= 0 ? Vec3f(J.mov_box.R.col(sym).normalized()) : c.rsel.axis;
    const Vec3f rp = sym >= 0 ? J.mov_box.c : c.rsel.pivot;
    c.blocked = {
        range_blocked_fraction(obstacles(), J, MotionType::kRotation, ra, rp, c.rsel.range.lo, c.rsel.range.hi),
        range_blocked_fraction(obstacles(), J, MotionType::kTranslation, c.tsel.axis, c.tsel.pivot, c.tsel.range.lo,
                               c.tsel.range.hi)};
    prefer_unblocked(c.dec, c.blocked[0], c.blocked[1], cfg.resolve.type_blocked_margin);
  }
  if (c.dec.type == MotionType::kRotation && sym >= 0) {
    turn_about_symmetry_axis(c.rsel, J.mov_box, sym, cfg.resolve.symmetric_full_turn);
    c.symmetric = true;
  }
  c.trust = joint_trust(rot, tra, c.dec, c.symmetric, x.prior_r, x.prior_t, cfg.resolve);
  // After the trust, which judges the fits themselves: the frame axis a box axis tilted by
  // sampling noise stands for.
  auto to_frame = [&](Vec3f& axis) {  // whether the axis moved
    const Vec3f framed = frame_axis(axis, sh.up_rotation, cfg.resolve.frame_axis_degrees);
    const bool moved = framed != axis;
    axis = framed;
    return moved;
  };
  // The upright box axis a pitched minimum-volume box axis stands for, then the frame axis.
  c.tsel.axis = upright_box_axis(c.tsel.axis, x.motion[size_t(jg)].moving_ybox, cfg.resolve.slider_upright_degrees);
  c.frame_axis = {to_frame(c.rsel.axis), to_frame(c.tsel.axis)};
  // After the frame axis, so the cut follows the axis reported; the type and the trust judged
  // the ranges as fitted.
  if (x.embree && cfg.resolve.range_clearance > 0 && !c.symmetric) {
    TypeAnnotation& a = c.dec.type == MotionType::kRotation ? c.rsel : c.tsel;
    for (double* end : {&a.range.lo, &a.range.hi})
      *end = free_range_end(obstacles(), J, c.dec.type, a.axis, a.pivot, *end, cfg.resolve.range_clearance);
  }
  const Part& part = sh.parts[size_t(p)];
  const auto [sigma, dg] = part_measures(part.mesh, cfg.resolve.sigma_samples, mr.split(uint64_t(p)));
  // root: resolve_shape sets it for the supporting roots, which needs the whole shape.
  c.static_input = {J.mov_part_indices, J.base_part_indices.empty() ? -1 : J.base_part_indices[0], c.dec.confidence,
                    sigma, part.area};
  c.diag = dg;
}

// One part's entry of shapes/<id>.json.
PartResult part_result(const Shape& sh, const Joint& J, int32_t p, const PartChoice& c, const PartStaticDecision& st,
                       bool with_blocked) {
  const Part& part = sh.parts[size_t(p)];
  const JointDecision& d = c.dec;
  const TypeAnnotation& a = d.chosen();
  PartResult r;
  r.mobility_index = part.mobility_index;
  r.filtered_index = p;
  r.name = part.name;
  r.type = st.is_static ? MotionType::kStatic : d.type;
  r.motion = d.type;
  r.axis = a.axis.cast<double>();
  r.origin = a.pivot.cast<double>();
  r.origin_used = d.type == MotionType::kRotation;
  r.symmetry_axis = c.symmetric;
  r.contact_pivot = c.contact_pivot && d.type == MotionType::kRotation;
  r.contact_axis = c.contact_axis && d.type == MotionType::kRotation;
  r.frame_axis = c.frame_axis[d.type == MotionType::kRotation ? 0 : 1];
  r.off_face = c.slider_turn == SliderTurn::kOffFace;
  r.sideways_turn = c.slider_turn == SliderTurn::kSideways;
  r.lo = a.range.lo, r.hi = a.range.hi;
  for (int32_t m : J.mov_part_indices) r.moving_group.push_back(sh.parts[size_t(m)].mobility_index);
  for (int32_t b : J.base_part_indices) r.base.push_back(sh.parts[size_t(b)].mobility_index);
  r.confidence = {c.rsel.range.confidence, c.tsel.range.confidence, d.confidence, st.c_mov, st.c_base};
  r.trust = {c.trust.value, c.trust.agreement, c.trust.margin, c.trust.fit};
  r.chosen_rotation = c.rsel.iteration, r.chosen_translation = c.tsel.iteration;
  r.group = a.group;
  r.n_valid = a.range.n_valid, r.n_bins = a.range.n_bins;
  r.root = part.is_root;
  r.support = c.static_input.root;
  r.sigma = c.static_input.sigma, r.part_diag = c.diag;
  const GroundTruth& g = part.gt;
  r.pose_offset = g.pose_offset;
  r.gt = {g.type, g.axis, g.center, g.min, g.max, g.rebased_min(), g.rebased_max()};
  if (with_blocked) r.blocked = c.blocked;
  return r;
}

// §6.2 - §6.5 for one shape: each part's joint, then the static decision over its parts.
ShapeResult resolve_shape(const ResolveContext& x, const Dataset& data, const Shape& sh) {
  const int32_t n = int32_t(sh.parts.size());
  const Rng mr = Rng(x.cfg.seed).split(kKeyMeasure).split(shape_stream(sh.id));
  std::vector<PartChoice> choice(static_cast<size_t>(n));
  std::vector<bool> root;
  std::vector<double> footprint;
  for (int32_t p = 0; p < n; ++p) {
    choose_part(x, sh, data.joints[size_t(sh.first_joint + p)], p, mr, choice[size_t(p)]);
    root.push_back(sh.parts[size_t(p)].is_root);
    footprint.push_back(sh.parts[size_t(p)].footprint);
  }
  const std::vector<bool> support = supporting_roots(root, footprint, x.cfg.resolve.support_footprint);
  std::vector<PartStaticInput> sin;
  for (int32_t p = 0; p < n; ++p) {
    choice[size_t(p)].static_input.root = support[size_t(p)];
    sin.push_back(choice[size_t(p)].static_input);
  }
  const std::vector<PartStaticDecision> st = decide_static(sin, x.cfg.resolve);
  ShapeResult res{sh.id, sh.category, sh.up_rotation, {}};
  for (int32_t p = 0; p < n; ++p)
    res.parts.push_back(part_result(sh, data.joints[size_t(sh.first_joint + p)], p, choice[size_t(p)], st[size_t(p)],
                                    x.cfg.resolve.type_blocked_margin > 0));
  return res;
}

// §6 for every shape into shapes/; returns the count of each predicted type.
std::map<std::string, int> resolve_stage(RunContext& rc, const Dataset& data, std::span<const MotionJoint> motion,
                                         const MotionState& ms) {
  const auto t0 = Clock::now();
  rc.report("resolve", -1, rc.steps - 1, 1, 1, rc.work.empty() ? 0.0 : rc.work.back().total());
  fs::create_directories(rc.out / "shapes");
  const MotionWeights wr = rc.cfg.motion(MotionType::kRotation).w, wt = rc.cfg.motion(MotionType::kTranslation).w;
  std::optional<EmbreeDevice> embree;  // for type_blocked_margin and range_clearance
  if (rc.cfg.resolve.type_blocked_margin > 0 || rc.cfg.resolve.range_clearance > 0) embree.emplace();
  const double wl = rc.cfg.resolve.type_local_weight;
  const ResolveContext x{rc.cfg, ms, motion, type_prior(wr, wl), type_prior(wt, wl), embree ? &*embree : nullptr};
  std::map<std::string, int> predicted;
  for (const Shape& sh : data.shapes) {
    const ShapeResult res = resolve_shape(x, data, sh);
    for (const PartResult& r : res.parts) ++predicted[std::string(motion_name(r.type))];
    write_file_durable(rc.out / "shapes" / (sh.id + ".json"), shape_result_json(res));
  }
  rc.record_time("resolve", since(t0));
  return predicted;
}

// run.json: versions, input, configuration, counts, drops, checkpoints and stage times.
json run_json(const RunContext& rc, const Dataset& data, const RunCheckpoint& this_run, const Grouping& grouping,
              const std::map<std::string, int>& predicted) {
  json drops = json::array();
  std::map<std::string, int> drop_counts;
  for (const Drop& d : data.drops) {
    drops.push_back(
        {{"shape", d.shape_id}, {"part", d.part}, {"reason", std::string(to_string(d.reason))}, {"detail", d.detail}});
    ++drop_counts[std::string(to_string(d.reason))];
  }
  std::map<std::string, int> gt_counts;
  for (const Joint& j : data.joints) ++gt_counts[std::string(motion_name(j.gt.type))];
  const RunSummary& sum = rc.sum;
  json seconds = json::object();
  for (const StageTime& t : sum.stages) seconds[t.stage] = t.seconds;
  return {{"format", kFormat},
          {"versions", {{"ukmd", kVersion}, {"run_format", kFormat}}},
          {"input", this_run.input.string()},
          {"category", data.category},
          {"seed", rc.cfg.seed},
          {"threads", num_threads()},
          {"config", run_config_to_json(rc.cfg)},
          {"counts",
           {{"folders", data.stats.folders},
            {"shapes", sum.shapes},
            {"parts", sum.parts},
            {"joints", sum.joints},
            {"gt", gt_counts},
            {"predicted", predicted}}},
          {"drops", drops},
          {"drop_counts", drop_counts},
          {"grouping_pair_epochs", grouping.epochs},
          {"checkpoints", {{"written", sum.checkpoints_written}, {"loaded", sum.checkpoints_loaded}}},
          {"timing_seconds", seconds},
          {"stages", stages_json(sum.stages)},
          {"timing_total_seconds", total_seconds(sum.stages)}};
}

}  // namespace

RunSummary run_category(const fs::path& input, const fs::path& out, const RunConfig& cfg, const RunOptions& opt) {
  cfg.validate();
  const auto t_start = Clock::now();
  RunSummary sum;
  RunContext rc(out, cfg, opt, sum);
  const RunCheckpoint this_run{fs::absolute(input).lexically_normal(), cfg};
  prepare_output(rc, this_run);
  rc.load_timing();
  const Dataset data = load_stage(rc, input, this_run);
  const int cluster = std::min(cfg.grouping.cluster_size, sum.joints - 1);
  const std::optional<Grouping> grouping = grouping_stage(rc, data, cluster);
  if (!grouping) return sum;

  std::vector<MotionJoint> mj;
  mj.reserve(data.joints.size());
  for (const Joint& j : data.joints) mj.push_back(motion_joint_from(j));
  if (cfg.motion_slider_clearance) measure_clearance(data, mj, cfg.motion(MotionType::kTranslation));
  MotionState ms;
  for (int it = 0; it < cfg.iteration.iterations; ++it)
    for (int ti = 0; ti < 2; ++ti) {
      StageId s{it,
                ti,
                1 + 2 * it + ti,
                ti == 0 ? MotionType::kRotation : MotionType::kTranslation,
                "",
                std::min(cfg.iteration.targets, cluster),
                std::min(cfg.iteration.validation_targets, cluster)};
      s.name = "it" + std::to_string(it) + "_" + type_key(s.type);
      if (!motion_stage(rc, data, *grouping, mj, ms, s)) return sum;
    }

  // The outputs are rank 0's to write; every other rank holds the same fits.
  sum.seconds = since(t_start);
  if (!rc.opt.share.root()) return sum.completed = true, sum;
  const std::map<std::string, int> predicted = resolve_stage(rc, data, mj, ms);
  sum.stages = stages_of(rc.timing);
  write_file_durable(out / "run.json", run_json(rc, data, this_run, *grouping, predicted).dump(1));
  sum.completed = true;
  sum.seconds = since(t_start);
  return sum;
}

}  // namespace ukmd::pipeline
