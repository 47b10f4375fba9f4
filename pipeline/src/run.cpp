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

#include "ukmd/engine/box.h"
#include "ukmd/engine/file.h"
#include "ukmd/engine/mesh.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/sampling.h"
#include "ukmd/pipeline/clearance.h"
#include "ukmd/pipeline/dataset.h"
#include "ukmd/pipeline/embedding.h"
#include "ukmd/pipeline/grouping.h"
#include "ukmd/pipeline/motion.h"
#include "ukmd/pipeline/motion_joint.h"
#include "ukmd/pipeline/resolve.h"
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

json read_json(const fs::path& p) {
  try {
    return json::parse(read_file(p));
  } catch (const json::exception& e) {
    throw InputError("[pipeline] malformed " + p.string() + ": " + e.what());
  }
}

const char* type_key(MotionType t) { return t == MotionType::kRotation ? "rotation" : "translation"; }
const char* out_type(MotionType t) {
  return t == MotionType::kRotation ? "hinge" : t == MotionType::kTranslation ? "slider" : "static";
}
json vec(const Vec3f& v) { return json::array({v.x(), v.y(), v.z()}); }
json vec(const Vec3d& v) { return json::array({v.x(), v.y(), v.z()}); }
Vec3f vec3f(const json& j) { return {j.at(0).get<float>(), j.at(1).get<float>(), j.at(2).get<float>()}; }

json annotation_json(const TypeAnnotation& a) {
  return {{"iteration", a.iteration}, {"group_loss", a.group_loss}, {"axis", vec(a.axis)},
          {"pivot", vec(a.pivot)},   {"group", a.group},            {"values", a.values},
          {"errors", a.errors}};
}

// The range and confidence are derived from the stored values and errors with the
// current resolve settings, so a resumed run may change them without re-fitting.
TypeAnnotation annotation_from(const json& j, MotionType type, const RangeConfig& range_cfg) {
  TypeAnnotation a;
  a.iteration = j.at("iteration").get<int>();
  a.group_loss = j.at("group_loss").get<double>();
  a.axis = vec3f(j.at("axis"));
  a.pivot = vec3f(j.at("pivot"));
  a.group = j.at("group").get<std::vector<int32_t>>();
  a.values = j.at("values").get<std::vector<float>>();
  a.errors = j.at("errors").get<std::vector<float>>();
  a.range = motion_range(type, a.values, a.errors, range_cfg);
  return a;
}

// A checkpoint that does not fit this run (another run's, or damaged) is refused, naming it.
[[noreturn]] void bad_checkpoint(const fs::path& p, const std::string& why) {
  throw InputError("[pipeline] --resume: " + p.string() + " " + why + " (start again with --force)");
}

// f() reading the parsed checkpoint `p`; a missing key or a value of the wrong kind names it.
template <class F>
auto checkpoint_field(const fs::path& p, F&& f) {
  try {
    return f();
  } catch (const json::exception& e) {
    bad_checkpoint(p, std::string("is malformed: ") + e.what());
  }
}

bool indices_in_range(const std::vector<int32_t>& v, int32_t n) {
  return std::all_of(v.begin(), v.end(), [&](int32_t i) { return i >= 0 && i < n; });
}

// Sigma (mean OBB half-extent) and AABB diagonal of `samples` surface samples of a mesh.
std::pair<double, double> part_measures(const Mesh& mesh, int samples, Rng rng) {
  if (mesh.F.rows() == 0) return {1.0, 1.0};
  const Points P = sample_surface(mesh, samples, rng);
  const Box b = min_volume_box(P);
  const Aabb a = bounding_box(P);
  return {double(b.z.mean()), double((a.hi - a.lo).norm())};
}

}  // namespace

void write_file_atomic(const fs::path& path, const std::string& text) { write_file_durable(path, text); }

std::pair<fs::path, RunConfig> checkpointed_run(const fs::path& out) {
  const fs::path p = out / "checkpoints" / "config.json";
  if (!fs::exists(p)) throw InputError("[pipeline] no checkpointed run in " + out.string());
  const json j = read_json(p);
  RunConfig c = RunConfig::make(j.at("config").at("profile").get<std::string>());
  apply_run_config_json(j.at("config"), c);
  return {fs::path(j.at("input").get<std::string>()), c};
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
  const json cfg_json = run_config_to_json(cfg);
  const json stored = {{"input", fs::absolute(input).lexically_normal().string()}, {"config", cfg_json}};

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
    // Resolve settings act only after the last checkpoint, so they may change on resume.
    json old = read_json(ck / "config.json"), now = stored;
    // Read back through the current reader: a key added since the checkpoint was written
    // takes its default, which is the behaviour the checkpoint was computed with.
    if (old.contains("config")) {
      try {
        RunConfig was = RunConfig::make(old["config"].at("profile").get<std::string>());
        apply_run_config_json(old["config"], was);
        old["config"] = run_config_to_json(was);
      } catch (const std::exception& e) {
        throw OutputExists("[pipeline] --resume: unreadable configuration in " + (ck / "config.json").string() + ": " +
                           e.what());
      }
    }
    const bool resolve_changed = old.contains("config") && old["config"].value("resolve", json()) != now["config"]["resolve"];
    if (old.contains("config")) old["config"].erase("resolve");
    now["config"].erase("resolve");
    if (old != now)
      throw OutputExists("[pipeline] --resume: the input or configuration differs from the checkpointed run in " +
                         out.string());
    if (resolve_changed) {
      log("resolve settings differ from the checkpointed run: resolving the stored fits again");
      write_file_atomic(ck / "config.json", stored.dump(1));
    }
  }
  json timing = fs::exists(ck / "timing.json") ? read_json(ck / "timing.json") : json::object();
  auto record_time = [&](const std::string& stage, double s) {
    timing[stage] = s;
    write_file_atomic(ck / "timing.json", timing.dump(1));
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
  if (!fs::exists(ck / "config.json")) write_file_atomic(ck / "config.json", stored.dump(1));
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
    const json g = read_json(gf);
    grouping = checkpoint_field(gf, [&] {
      Grouping x;
      x.n = g.at("n").get<int32_t>();
      x.distance = g.at("distance").get<std::vector<double>>();
      x.clusters = g.at("clusters").get<std::vector<std::vector<int32_t>>>();
      x.epochs = g.at("epochs").get<int64_t>();
      return x;
    });
    if (grouping.n != N) bad_checkpoint(gf, "has " + std::to_string(grouping.n) + " joints, the run " + std::to_string(N));
    if (grouping.distance.size() != size_t(N) * size_t(N) || grouping.clusters.size() != size_t(N))
      bad_checkpoint(gf, "does not hold N x N distances and N clusters");
    for (const auto& c : grouping.clusters)
      if (!indices_in_range(c, N)) bad_checkpoint(gf, "has a cluster member outside 0.." + std::to_string(N - 1));
    ++sum.checkpoints_loaded;
  } else {
    t0 = Clock::now();
    GroupingConfig gc = cfg.grouping;
    gc.cluster_size = cluster;
    grouping = compute_grouping(data.joints, gc, [&](int64_t d, int64_t t) { report("grouping", -1, 0, d, t); });
    const json g = {{"n", grouping.n}, {"distance", grouping.distance}, {"clusters", grouping.clusters},
                    {"epochs", grouping.epochs}};
    write_file_atomic(ck / "grouping.json", g.dump());
    record_time("grouping", since(t0));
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
        const json j = read_json(jf);
        std::vector<TypeAnnotation> a = checkpoint_field(jf, [&] {
          std::vector<TypeAnnotation> v;
          for (const json& e : j.at("joints")) v.push_back(annotation_from(e, type, cfg.resolve.range));
          return v;
        });
        if (a.size() != size_t(N)) bad_checkpoint(jf, "has " + std::to_string(a.size()) + " joints, the run " + std::to_string(N));
        for (const TypeAnnotation& x : a)
          if (!indices_in_range(x.group, N) || x.values.size() != x.errors.size() || x.values.empty())
            bad_checkpoint(jf, "has a joint whose group or validation does not fit the run");
        ann[ti].push_back(std::move(a));
        if (j.contains("alpha")) {
          enc_file[ti] = ef;
          enc_alpha[ti] = checkpoint_field(jf, [&] { return j.at("alpha").get<double>(); });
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
      const int64_t block = std::max<int64_t>(int64_t(2 * num_threads()), 8);
      for (int64_t b = 0; b < N; b += block) {
        const int64_t e = std::min<int64_t>(N, b + block);
        std::vector<MotionFit> f = fit_motion(mj, std::span<const MotionGroup>(groups).subspan(size_t(b), size_t(e - b)), mc);
        for (auto& x : f) fits.push_back(std::move(x));
        report(type_key(type), it, step, e, 2 * int64_t(N), work[size_t(step)].fit * double(e) / double(N));
      }
      // Encoder training on this iteration's errors (§5.4; it = 0 only with G11).
      json step_json = json::object();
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
        step_json["alpha"] = enc_alpha[ti];
        step_json["encoder_loss"] = loss;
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
      std::vector<TypeAnnotation> a(static_cast<size_t>(N));
      json arr = json::array();
      for (int32_t s = 0; s < N; ++s) {
        TypeAnnotation& x = a[size_t(s)];
        x.iteration = it;
        x.group_loss = fits[size_t(s)].group_loss;
        x.axis = fits[size_t(s)].axis_snapped;
        x.pivot = fits[size_t(s)].pivot;
        x.group = {s};
        for (int32_t t : groups[size_t(s)].targets) x.group.push_back(t);
        x.values = vals[size_t(s)].values;
        x.errors = vals[size_t(s)].errors;
        arr.push_back(annotation_json(x));
      }
      step_json["joints"] = std::move(arr);
      write_file_atomic(jf, step_json.dump());
      // Reload through JSON so a resumed and an uninterrupted run hold identical values.
      std::vector<TypeAnnotation> back;
      for (const json& x : step_json["joints"]) back.push_back(annotation_from(x, type, cfg.resolve.range));
      ann[ti].push_back(std::move(back));
      record_time(name, since(t0));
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
                        dec[size_t(p)].confidence, sigma, sh.parts[size_t(p)].area};
      diag[size_t(p)] = dg;
    }
    const std::vector<PartStaticDecision> st = decide_static(sin, cfg.resolve);
    json parts = json::array();
    for (int32_t p = 0; p < n; ++p) {
      const Part& part = sh.parts[size_t(p)];
      const Joint& J = data.joints[size_t(sh.first_joint + p)];
      const JointDecision& d = dec[size_t(p)];
      const TypeAnnotation& c = d.chosen();
      const MotionType type = st[size_t(p)].is_static ? MotionType::kStatic : d.type;
      ++predicted[out_type(type)];
      std::vector<int32_t> mov, base;
      for (int32_t m : J.mov_part_indices) mov.push_back(sh.parts[size_t(m)].mobility_index);
      for (int32_t b : J.base_part_indices) base.push_back(sh.parts[size_t(b)].mobility_index);
      const GroundTruth& g = part.gt;
      json gt = {{"type", out_type(g.type)},
                 {"axis", vec(g.axis)},
                 {"origin", vec(g.center)},
                 {"range", {g.min, g.max}},
                 {"range_rebased", {g.rebased_min(), g.rebased_max()}}};
      parts.push_back({{"mobility_index", part.mobility_index},
                       {"filtered_index", p},
                       {"name", part.name},
                       {"type", out_type(type)},
                       {"motion", out_type(d.type)},
                       {"axis", vec(c.axis)},
                       {"origin", vec(c.pivot)},
                       {"origin_used", d.type == MotionType::kRotation},
                       {"symmetry_axis", bool(symmetric[size_t(p)])},
                       {"range", {c.range.lo, c.range.hi}},
                       {"units", d.type == MotionType::kRotation ? "radians" : "length"},
                       {"moving_group", mov},
                       {"base", base},
                       {"confidence",
                        {{"rotation", rsel[size_t(p)].range.confidence},
                         {"translation", tsel[size_t(p)].range.confidence},
                         {"joint", d.confidence},
                         {"moving", st[size_t(p)].c_mov},
                         {"base", st[size_t(p)].c_base}}},
                       {"trust",
                        {{"value", trust[size_t(p)].value},
                         {"agreement", trust[size_t(p)].agreement},
                         {"margin", trust[size_t(p)].margin},
                         {"fit", trust[size_t(p)].fit}}},
                       {"chosen_iteration", {{"rotation", rsel[size_t(p)].iteration}, {"translation", tsel[size_t(p)].iteration}}},
                       {"group", c.group},
                       {"n_valid", c.range.n_valid},
                       {"n_bins", c.range.n_bins},
                       {"root", part.is_root},
                       {"sigma", sin[size_t(p)].sigma},
                       {"part_diag", diag[size_t(p)]},
                       {"pose_offset", g.pose_offset},
                       {"gt", gt}});
      if (embree) parts.back()["blocked"] = {{"rotation", blocked[size_t(p)][0]}, {"translation", blocked[size_t(p)][1]}};
    }
    const json doc = {{"shape_id", sh.id}, {"category", sh.category}, {"up_rotation", sh.up_rotation},
                      {"frame", "shape frame after pose variation (+Y up); range 0 = this pose"},
                      {"parts", parts}};
    write_file_atomic(out / "shapes" / (sh.id + ".json"), doc.dump(1));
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
  for (const Joint& j : data.joints) ++gt_counts[out_type(j.gt.type)];
  double total = 0;
  for (auto it = timing.begin(); it != timing.end(); ++it) total += it->get<double>();
  json run = {{"format", kFormat},
              {"versions", {{"ukmd", kVersion}, {"run_format", kFormat}}},
              {"input", stored["input"]},
              {"category", data.category},
              {"seed", cfg.seed},
              {"threads", num_threads()},
              {"config", cfg_json},
              {"counts",
               {{"folders", data.stats.folders}, {"shapes", sum.shapes}, {"parts", sum.parts}, {"joints", N},
                {"gt", gt_counts}, {"predicted", predicted}}},
              {"drops", drops},
              {"drop_counts", drop_counts},
              {"grouping_pair_epochs", grouping.epochs},
              {"checkpoints", {{"written", sum.checkpoints_written}, {"loaded", sum.checkpoints_loaded}}},
              {"timing_seconds", timing},
              {"timing_total_seconds", total}};
  write_file_atomic(out / "run.json", run.dump(1));
  sum.completed = true;
  sum.seconds = since(t_start);
  return sum;
}

}  // namespace ukmd::pipeline
