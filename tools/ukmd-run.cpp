// ukmd-run: the whole method on one category folder (pipeline/METHOD.md §1-§6), see pipeline/run/run.h.
//   ukmd-run <category folder> -o <out> [--profile paper|fast] [--config file.json] [--seed S]
//            [--threads T] [--resume | --force] [common overrides]
//   ukmd-run <folder of categories> -o <out> [--categories A,B]   each category into
//                                       <out>/<name> (resumable), then the evaluation of all
//   ukmd-run --resume -o <out>          continue a killed run (input and config from <out>)
//   ukmd-run --resume -o <out> --config resolve.json   resolve the stored fits again with
//                                       other resolve settings (nothing is re-fitted)
//   ukmd-run --demo -o <out>            synthetic collection -> run -> evaluation table
//   mpirun -np N ukmd-run <category folder> -o <out> ...   (an MPI build) the run shared by N
//                                       ranks, the same outputs as one process (run.h WorkShare)
// Precedence: profile defaults < --config file < flags.
// Exit codes: 0 done, 1 bad input or a failed run, 2 bad usage, 3 stopped by --stop-after.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "ukmd/engine/file.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/pipeline/output/evaluate.h"
#include "ukmd/pipeline/run/run.h"
#include "ukmd/pipeline/load/synthetic.h"

#ifdef UKMD_WITH_MPI
#include <mpi.h>
#endif

namespace fs = std::filesystem;
using namespace ukmd;
using namespace ukmd::pipeline;

namespace {

using Clock = std::chrono::steady_clock;

struct ProgressPrinter {
  bool tty = false;
  bool quiet = false;
  Clock::time_point start = Clock::now(), last_line = Clock::now() - std::chrono::hours(1);
  double start_fraction = -1;
  int last_step = -1;
  std::string last_stage, last_category;

  void operator()(const RunProgress& p) {
    if (quiet) return;
    if (p.category != last_category) {  // a sweep's next category: its own ETA
      last_category = p.category;
      start = Clock::now();
      start_fraction = -1;
      last_step = -1;
    }
    const double el = std::chrono::duration<double>(Clock::now() - start).count();
    if (start_fraction < 0) start_fraction = p.fraction;
    const double gained = p.fraction - start_fraction;
    const double eta = gained > 1e-6 ? el * (1.0 - p.fraction) / gained : -1;
    char what[160];
    const std::string cat = p.category.empty() ? "" : "[" + p.category + "] ";
    if (p.iteration >= 0) std::snprintf(what, sizeof what, "%s%-19s it %d", cat.c_str(), p.stage.c_str(), p.iteration);
    else std::snprintf(what, sizeof what, "%s%-16s", cat.c_str(), p.stage.c_str());
    char eta_s[32] = "--:--";  // m:ss, or h:mm:ss from an hour on
    if (eta >= 0 && eta < 3600) std::snprintf(eta_s, sizeof eta_s, "%02d:%02d", int(eta) / 60, int(eta) % 60);
    else if (eta >= 3600)
      std::snprintf(eta_s, sizeof eta_s, "%d:%02d:%02d", int(eta) / 3600, int(eta) / 60 % 60, int(eta) % 60);
    if (tty) {
      const int width = 30, fill = int(p.fraction * width + 0.5);
      std::string bar(size_t(fill), '#');
      bar.resize(size_t(width), '.');
      std::fprintf(stderr, "\r[%s] %5.1f%% %s step %d/%d %lld/%lld  ETA %s   ", bar.c_str(), 100 * p.fraction, what,
                   p.step + 1, p.steps, (long long)p.done, (long long)p.total, eta_s);
      std::fflush(stderr);
      return;
    }
    const bool new_step = p.step != last_step || p.stage != last_stage;
    if (!new_step && std::chrono::duration<double>(Clock::now() - last_line).count() < 10) return;
    last_step = p.step;
    last_stage = p.stage;
    last_line = Clock::now();
    std::fprintf(stderr, "ukmd-run: %5.1f%% %s step %d/%d %lld/%lld ETA %s\n", 100 * p.fraction, what, p.step + 1,
                 p.steps, (long long)p.done, (long long)p.total, eta_s);
  }
  void end() {
    if (tty && !quiet) std::fprintf(stderr, "\n");
  }
};

// The processes sharing this run: MPI's world in an MPI build started by mpirun, else one.
// Each rank keeps its OpenMP threads; only the main thread calls MPI.
class World {
 public:
  World(int& argc, char**& argv) {
#ifdef UKMD_WITH_MPI
    int provided = 0;
    MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
    MPI_Comm_rank(MPI_COMM_WORLD, &share.rank);
    MPI_Comm_size(MPI_COMM_WORLD, &share.size);
    if (share.size > 1) share.allgather = allgather;
#else
    (void)argc, (void)argv;
#endif
  }
  ~World() {
#ifdef UKMD_WITH_MPI
    MPI_Finalize();
#endif
  }
  World(const World&) = delete;
  World& operator=(const World&) = delete;
  // Ends the whole run (every rank) with `code`: one rank's error must not leave the others
  // waiting in a gather.
  [[noreturn]] void fail(int code) {
#ifdef UKMD_WITH_MPI
    if (share.size > 1) MPI_Abort(MPI_COMM_WORLD, code);
#endif
    std::exit(code);
  }
  ukmd::pipeline::WorkShare share;

 private:
#ifdef UKMD_WITH_MPI
  static std::vector<std::string> allgather(std::string_view mine) {
    int size = 0;
    MPI_Comm_size(MPI_COMM_WORLD, &size);
    long long n = static_cast<long long>(mine.size());
    std::vector<long long> ns(static_cast<size_t>(size));
    MPI_Allgather(&n, 1, MPI_LONG_LONG, ns.data(), 1, MPI_LONG_LONG, MPI_COMM_WORLD);
    std::vector<int> counts(static_cast<size_t>(size)), offsets(static_cast<size_t>(size));
    long long total = 0;
    for (int r = 0; r < size; ++r) {
      if (ns[size_t(r)] > (1ll << 30)) throw std::runtime_error("ukmd-run: a rank's results exceed 1 GiB");
      counts[size_t(r)] = static_cast<int>(ns[size_t(r)]), offsets[size_t(r)] = static_cast<int>(total);
      total += ns[size_t(r)];
    }
    if (total > (1ll << 31) - 1) throw std::runtime_error("ukmd-run: the gathered results exceed 2 GiB");
    std::string all(static_cast<size_t>(total), '\0');
    MPI_Allgatherv(mine.data(), static_cast<int>(n), MPI_BYTE, all.data(), counts.data(), offsets.data(), MPI_BYTE,
                   MPI_COMM_WORLD);
    std::vector<std::string> out;
    for (int r = 0; r < size; ++r) out.push_back(all.substr(size_t(offsets[size_t(r)]), size_t(counts[size_t(r)])));
    return out;
  }
#endif
};

// An error: reported (with the rank when there are several) and, under MPI, the end of every
// rank.
int failed(World& world, const char* what, int code) {
  if (world.share.size > 1) {
    std::fprintf(stderr, "ukmd-run: rank %d: %s\n", world.share.rank, what);
    world.fail(code);
  }
  std::fprintf(stderr, "ukmd-run: %s\n", what);
  return code;
}

// A folder of categories: each into out/<name>, then a summary and the evaluation of all.
int run_sweep(const fs::path& in, const fs::path& out, const RunConfig& cfg, const RunOptions& opt,
              const std::vector<std::string>& only, ProgressPrinter& pp) {
  const std::vector<CategoryOutcome> res = run_categories(in, out, cfg, opt, only);
  pp.end();
  std::vector<fs::path> done;
  bool stopped = false;
  std::fprintf(stderr, "ukmd-run: sweep of %zu categories -> %s\n", res.size(), out.string().c_str());
  for (const CategoryOutcome& o : res) {
    if (o.completed) {
      done.push_back(o.out);
      std::fprintf(stderr, "  %-20s done    %4d shapes %5d joints %8.1f s\n", o.name.c_str(), o.summary.shapes,
                   o.summary.joints, o.summary.seconds);
    } else if (!o.error.empty()) {
      std::fprintf(stderr, "  %-20s failed  %s\n", o.name.c_str(), o.error.c_str());
    } else {
      stopped = true;
      std::fprintf(stderr, "  %-20s not finished\n", o.name.c_str());
    }
  }
  if (stopped) {
    std::fprintf(stderr, "ukmd-run: stopped (--stop-after); continue with --resume -o %s\n", out.string().c_str());
    return 3;
  }
  if (!done.empty()) {
    const nlohmann::json rep = evaluate_runs(done);
    const std::string md = evaluation_markdown(rep);
    write_file_durable(out / "eval.md", md);
    write_file_durable(out / "eval.json", rep.dump(1));
    std::printf("%s", md.c_str());
  }
  return done.size() == res.size() ? 0 : 1;
}

// The flags that set one configuration key each: the one table that --help, parsing and
// application read. A value is checked by its validator here and by the configuration reader
// (apply_run_config_json) for its key's type, so a flag and the same key in --config behave
// alike. Adding such a flag is one row.
struct ConfigFlag {
  const char* flag;
  const char* key;  // dotted, as in run.json "config"
  const char* help;
  CLI::Validator check;
};
const std::vector<ConfigFlag>& config_flags() {
  static const std::vector<ConfigFlag> table = {
      {"--iterations", "iteration.iterations", "outer iterations (it = 0 .. n-1)", CLI::PositiveNumber},
      {"--targets", "iteration.targets", "targets per source (k)", CLI::PositiveNumber},
      {"--cluster-size", "grouping.cluster_size",
       "cluster members per joint (16); the validation targets follow it down", CLI::PositiveNumber},
      {"--pose-level", "load.pose_level", "pose variation level 0..5", CLI::Range(0, 5)},
      {"--grouping-epochs", "grouping.epochs", "pre-train epochs per restart", CLI::NonNegativeNumber},
      {"--grouping-points", "grouping.points", "points per cloud in the pre-train fit", CLI::PositiveNumber},
      {"--encoder-epochs", "encoder.epochs", "encoder training epochs per iteration", CLI::NonNegativeNumber},
      {"--motion-epochs", "motion.epochs", "motion fit and validation epochs (both types; 0: the profile's)",
       CLI::NonNegativeNumber},
      {"--forced-static", "resolve.forced_static", "part_zero | largest_area | none (G7)",
       CLI::IsMember({"part_zero", "largest_area", "none"})},
      {"--sampling", "iteration.sampling", "softmax_exp | exp (G8)", CLI::IsMember({"softmax_exp", "exp"})},
      {"--up-rotation", "load.random_up_rotation", "random rotation about +Y per shape (G3): true | false",
       CLI::IsMember({"true", "false"})},
  };
  return table;
}

nlohmann::json::json_pointer key_pointer(std::string key) {
  for (char& ch : key)
    if (ch == '.') ch = '/';
  return nlohmann::json::json_pointer("/" + key);
}

// The given flags' values over `c`, each as JSON of its key's kind (a number, a boolean or a
// name), through the configuration reader.
void apply_config_flags(const CLI::App& app, const std::vector<std::string>& values, RunConfig& c) {
  const nlohmann::json now = run_config_to_json(c);
  nlohmann::json j = nlohmann::json::object();
  const auto& table = config_flags();
  for (size_t i = 0; i < table.size(); ++i) {
    if (!app.count(table[i].flag)) continue;
    const auto ptr = key_pointer(table[i].key);
    j[ptr] = now.at(ptr).is_string() ? nlohmann::json(values[i]) : nlohmann::json::parse(values[i]);
  }
  apply_run_config_json(j, c);
  if (app.count("--cluster-size"))
    c.iteration.validation_targets = std::min(c.iteration.validation_targets, c.grouping.cluster_size);
}

// What the command line holds.
struct Args {
  std::string input, out, config_file, profile = "fast";
  std::optional<uint64_t> seed;
  int threads = 0;
  bool resume = false, force = false, demo = false, quiet = false;
  int stop_after = -1, crash_rank = -1;
  std::vector<std::string> flag_values = std::vector<std::string>(config_flags().size());
  std::string demo_category = "laptop";
  int demo_count = 6;
  std::vector<std::string> categories;
};

void add_options(CLI::App& app, Args& a) {
  // A decimal 0 .. 2^64-1 and nothing else: the integer conversion would wrap "-1" and
  // saturate "2^64" to the same 18446744073709551615.
  const CLI::Validator unsigned_64(
      [](std::string& s) -> std::string {
        uint64_t v = 0;
        const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
        if (s.empty() || ec != std::errc() || end != s.data() + s.size()) return "not an integer in 0 .. 2^64-1: " + s;
        return {};
      },
      "UINT64");
  app.add_option("input", a.input, "category folder (PartNet-Mobility layout), or a folder of category folders");
  app.add_option("--categories", a.categories,
                 "with a folder of categories: only these (folder names, comma-separated)")
      ->delimiter(',');
  app.add_option("-o,--out", a.out, "output folder")->required();
  app.add_option("--config", a.config_file, "JSON configuration (keys as in run.json \"config\")");
  app.add_option("--profile", a.profile, "fast (default: minutes) | paper (the released code's schedule: hours)")
      ->capture_default_str()
      ->check(CLI::IsMember({"paper", "fast"}));
  app.add_option("--seed", a.seed, "seed of every random choice (0 .. 2^64-1)")->check(unsigned_64);
  app.add_option("--threads", a.threads, "threads (0: all cores)")
      ->check(CLI::Range(0, ukmd::kMaxThreads))
      ->capture_default_str();
  app.add_flag("--resume", a.resume, "continue the run checkpointed in --out");
  app.add_flag("--force", a.force, "replace an existing run in --out");
  app.add_flag("--demo", a.demo, "generate a synthetic collection into <out>/data, run (fast profile), evaluate");
  app.add_option("--demo-category", a.demo_category, "cabinet | laptop | box | bucket")->capture_default_str();
  app.add_option("--demo-count", a.demo_count, "shapes the demo generates")
      ->capture_default_str()
      ->check(CLI::Range(2, 100));
  app.add_flag("-q,--quiet", a.quiet, "no progress output");
  const nlohmann::json kinds = run_config_to_json(RunConfig{});
  for (size_t i = 0; i < config_flags().size(); ++i) {
    const ConfigFlag& f = config_flags()[i];
    const nlohmann::json& k = kinds.at(key_pointer(f.key));
    app.add_option(f.flag, a.flag_values[i], std::string(f.help) + " [" + f.key + "]")
        ->check(f.check)
        ->type_name(k.is_boolean()          ? "BOOL"
                    : k.is_number_integer() ? "INT"
                    : k.is_number()         ? "FLOAT"
                                            : "NAME");
  }
  app.add_option("--stop-after", a.stop_after, "test hook: stop after this many checkpoints")->group("");
  app.add_option("--test-crash-rank", a.crash_rank, "test hook: with --stop-after, only this rank stops, and it dies")
      ->group("");
}

// The run's input and configuration. Precedence: profile defaults < --config < flags; a resume
// with no input starts from the checkpointed run (a sweep's from its first checkpointed
// category) and the flags apply over it as they would with the input given, so run_category
// refuses a change of a fixed key the same way in both.
std::pair<fs::path, RunConfig> input_and_config(const CLI::App& app, Args& a) {
  fs::path in = a.input;
  const fs::path outp = a.out;
  RunConfig cfg;
  auto read_config_file = [&] {
    std::ifstream f(a.config_file);
    if (!f) throw InputError("cannot read " + a.config_file);
    return nlohmann::json::parse(f);
  };
  auto apply_flags = [&](RunConfig& c) {
    if (a.seed) c.seed = *a.seed;
    apply_config_flags(app, a.flag_values, c);
  };
  fs::path ck_run = outp;
  if (a.resume && a.input.empty())
    if (const auto sw = sweep_input(outp)) {
      in = sw->root;
      if (a.categories.empty()) a.categories = sw->categories;
      for (const std::string& c : sw->categories)
        if (fs::exists(outp / c / "checkpoints" / "config.json")) {
          ck_run = outp / c;
          break;
        }
    }
  if (a.resume && a.input.empty() && fs::exists(ck_run / "checkpoints" / "config.json")) {
    const fs::path sweep_root = in;
    std::tie(in, cfg) = checkpointed_run(ck_run);
    if (ck_run != outp) in = sweep_root;
    if (app.count("--profile") && a.profile != profile_name(cfg.profile))
      throw std::runtime_error("--profile " + a.profile + ": the run in " + ck_run.string() +
                               " was checkpointed with " + profile_name(cfg.profile) +
                               "; start a new run (or --force) to change it");
    if (!a.config_file.empty()) apply_run_config_json(read_config_file(), cfg);
  } else {
    const nlohmann::json j = a.config_file.empty() ? nlohmann::json::object() : read_config_file();
    const std::string p = app.count("--profile") ? a.profile : j.value("profile", a.profile);
    cfg = RunConfig::make(p);
    apply_run_config_json(j, cfg);
    cfg.profile = profile_from_name(p);
    if (a.demo) apply_demo_sizes(cfg);  // the whole demo in about a minute on 2 threads
  }
  apply_flags(cfg);
  return {in, cfg};
}

// One category's run finished (or stopped): the summary, and for --demo the evaluation.
int report_run(const RunSummary& sum, const fs::path& outp, const Args& a, Clock::time_point t0) {
  if (!sum.completed) {
    std::fprintf(stderr, "ukmd-run: stopped after %d checkpoint(s) (--stop-after); continue with --resume\n",
                 sum.checkpoints_written);
    return 3;
  }
  std::fprintf(stderr, "ukmd-run: %d shapes, %d parts, %d joints -> %s (%.1f s, %d checkpoints loaded)\n", sum.shapes,
               sum.parts, sum.joints, outp.string().c_str(), sum.seconds, sum.checkpoints_loaded);
  if (!a.quiet) std::fprintf(stderr, "%s", stage_table(sum.stages).c_str());
  if (a.demo) {
    const std::vector<fs::path> outs = {outp};
    const nlohmann::json rep = evaluate_runs(outs);
    const std::string md = evaluation_markdown(rep);
    write_file_durable(outp / "eval.md", md);
    write_file_durable(outp / "eval.json", rep.dump(1));
    std::printf("%s", md.c_str());
    std::printf("\ndemo total %.1f s\n", std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  World world(argc, argv);
  const ukmd::pipeline::WorkShare& share = world.share;
  CLI::App app{"ukmd-run: unsupervised kinematic motion detection on a part-segmented category"};
  Args a;
  add_options(app, a);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    set_num_threads(a.threads);
    auto [in, cfg] = input_and_config(app, a);
    const fs::path outp = a.out;
    const auto t0 = Clock::now();
    if (a.demo) {
      const SynthCategory cat = synth_category_from_string(a.demo_category);
      const fs::path cat_dir = outp / "data" / std::string(model_cat(cat));
      if (!fs::exists(cat_dir)) write_synthetic_collection(cat, a.demo_count, cfg.seed, outp / "data");
      in = cat_dir;
      std::fprintf(stderr, "ukmd-run --demo: %d synthetic %s shapes in %s, %s profile, %d threads\n", a.demo_count,
                   a.demo_category.c_str(), cat_dir.string().c_str(), profile_name(cfg.profile), num_threads());
    }
    if (in.empty()) {
      std::fprintf(stderr, "ukmd-run: a category folder is required (or --resume / --demo)\n");
      return 2;
    }
    ProgressPrinter pp;
    pp.tty = isatty(fileno(stderr)) != 0;
    pp.quiet = a.quiet;
    RunOptions opt;
    opt.resume = a.resume;
    opt.force = a.force || (a.demo && !a.resume);
    opt.stop_after_checkpoints = a.crash_rank < 0 || a.crash_rank == share.rank ? a.stop_after : -1;
    opt.share = share;
    if (share.root()) {  // progress and log from one rank
      opt.progress = [&](const RunProgress& p) { pp(p); };
      opt.log = [&](const std::string& s) {
        if (a.quiet) return;
        if (pp.tty) std::fprintf(stderr, "\r\033[K");
        std::fprintf(stderr, "ukmd-run: %s\n", s.c_str());
      };
    }
    const bool sweep = !a.demo && !category_folders(in).empty();
    if (share.size > 1 && (sweep || a.demo)) {
      if (share.root()) std::fprintf(stderr, "ukmd-run: under MPI, give one category folder (not --demo or a sweep)\n");
      return 2;
    }
    if (sweep) return run_sweep(in, outp, cfg, opt, a.categories, pp);
    if (share.size > 1 && share.root())
      std::fprintf(stderr, "ukmd-run: %d ranks x %d threads\n", share.size, ukmd::num_threads());
    const RunSummary sum = run_category(in, outp, cfg, opt);
    pp.end();
    if (a.crash_rank == share.rank && !sum.completed) std::_Exit(9);  // the test hook's crash
    if (!share.root()) return sum.completed ? 0 : 3;
    return report_run(sum, outp, a, t0);
  } catch (const OutputExists& e) {
    return failed(world, e.what(), 1);
  } catch (const std::invalid_argument& e) {
    return failed(world, e.what(), 2);
  } catch (const std::exception& e) {
    return failed(world, e.what(), 1);
  }
}
