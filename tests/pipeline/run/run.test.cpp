// ukmd-run end to end on a tiny synthetic collection (fast profile, small sizes): outputs and
// their fields, refusal of an existing output, resume after a stop equals an uninterrupted
// run, and the configuration's JSON round trip; then the accuracy of a demo-sized run.
#include <doctest/doctest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "pipeline/dataset_fixtures.h"
#include "ukmd/engine/file.h"
#include "ukmd/pipeline/output/evaluate.h"
#include "ukmd/pipeline/run/run.h"
#include "ukmd/pipeline/load/synthetic.h"

using namespace ukmd;
using namespace ukmd::pipeline;
using ukmd::pipeline::testing::TempDir;
namespace fs = std::filesystem;

namespace {

RunConfig tiny_config() {
  RunConfig c = testing::tiny_run_config(11);
  c.resolve.forced_static = ForcedStatic::kPartZero;  // checked below
  return c;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::map<std::string, std::string> shape_files(const fs::path& out) {
  std::map<std::string, std::string> m;
  for (const auto& e : fs::directory_iterator(out / "shapes")) m[e.path().filename().string()] = slurp(e.path());
  return m;
}

}  // namespace

TEST_CASE("run_config: JSON round trip, unknown keys refused") {
  const RunConfig a = tiny_config();
  RunConfig b = RunConfig::make("fast");
  apply_run_config_json(run_config_to_json(a), b);
  CHECK(run_config_to_json(b) == run_config_to_json(a));
  CHECK_THROWS_AS(apply_run_config_json(nlohmann::json{{"grouping", {{"pointz", 3}}}}, b), std::invalid_argument);
  CHECK_THROWS_AS(apply_run_config_json(nlohmann::json{{"grouping", {{"points", "x"}}}}, b), std::invalid_argument);
  CHECK_THROWS_AS(RunConfig::make("slow"), std::invalid_argument);
  // Enum keys by name; combinations that cannot work are refused with the key named.
  apply_run_config_json(nlohmann::json{{"resolve", {{"type_choice", "strict_count"}}}}, b);
  CHECK(b.resolve.type_choice == TypeChoice::kStrictCount);
  CHECK_THROWS_AS(apply_run_config_json(nlohmann::json{{"resolve", {{"type_choice", "counts"}}}}, b),
                  std::invalid_argument);
  b.resolve.type_valid_error = 0;
  CHECK_THROWS_WITH_AS(b.validate(), doctest::Contains("type_valid_error"), std::invalid_argument);
  b = RunConfig::make("fast");
  apply_run_config_json(nlohmann::json{{"resolve", {{"type_local_weight", -1}}}}, b);
  CHECK_NOTHROW(b.validate());  // negative: each fit's own local weight
  b.resolve.type_local_weight = std::nan("");
  CHECK_THROWS_WITH_AS(b.validate(), doctest::Contains("type_local_weight"), std::invalid_argument);
  b = RunConfig::make("fast");
  for (const double bad : {-0.1, 1.0, std::nan("")}) {
    b.resolve.range_clearance = bad;
    CHECK_THROWS_WITH_AS(b.validate(), doctest::Contains("range_clearance"), std::invalid_argument);
  }
  b.resolve.range_clearance = 0;  // off
  CHECK_NOTHROW(b.validate());
  b = RunConfig::make("fast");
  b.motion_slider_clearance = true;
  b.motion_slider_box_axes = false;
  CHECK_THROWS_WITH_AS(b.validate(), doctest::Contains("slider_box_axes"), std::invalid_argument);
  b = RunConfig::make("fast");
  for (const double bad : {-1.0, 91.0, std::nan("")}) {
    b.motion_slider_distinct_degrees = bad;
    CHECK_THROWS_WITH_AS(b.validate(), doctest::Contains("slider_distinct_degrees"), std::invalid_argument);
  }
  apply_run_config_json(nlohmann::json{{"motion", {{"slider_distinct_degrees", 10}}}}, b);
  CHECK(b.motion(MotionType::kTranslation).slider_distinct_degrees == 10);
  CHECK_NOTHROW(b.validate());
  for (const double bad : {-1.0, 45.0, std::nan("")}) {
    b.resolve.slider_upright_degrees = bad;
    CHECK_THROWS_WITH_AS(b.validate(), doctest::Contains("slider_upright_degrees"), std::invalid_argument);
  }
  b.resolve.slider_upright_degrees = 10;
  for (const double bad : {-0.1, 1.5, std::nan("")}) {
    b.resolve.flat_slider_ratio = bad;
    CHECK_THROWS_WITH_AS(b.validate(), doctest::Contains("flat_slider_ratio"), std::invalid_argument);
  }
}

TEST_CASE("run_config: the visitor declares which keys a resumed run may change") {
  const RunConfig a = RunConfig::make("fast");
  CHECK(config_differences(a, a).empty());
  RunConfig b = a;
  b.seed = 3;
  b.resolve.root_static_weight = 1;
  b.resolve.type_choice = TypeChoice::kConfidence;
  const std::vector<ConfigDifference> d = config_differences(a, b);
  REQUIRE(d.size() == 3);
  CHECK(d[0].key == "seed");
  CHECK(d[0].was == "0");
  CHECK(d[0].now == "3");
  CHECK_FALSE(d[0].may_change_on_resume);
  for (size_t i = 1; i < 3; ++i) CHECK(d[i].may_change_on_resume);  // resolve keys
  CHECK(d[2].now == "\"confidence\"");
  b = a;
  b.profile = MotionProfile::Paper;
  b.motion_slider_box_axes = false;
  for (const ConfigDifference& x : config_differences(a, b)) CHECK_FALSE(x.may_change_on_resume);
}

TEST_CASE("run_category: tiny collection end to end, refusal, resume equality") {
  TempDir tmp;
  write_synthetic_collection(SynthCategory::kLaptop, 3, 5, tmp.path / "data");
  const fs::path in = tmp.path / "data" / "Laptop";
  const RunConfig cfg = tiny_config();

  const fs::path a = tmp.path / "a";
  std::vector<double> fractions;
  RunOptions watch;
  watch.progress = [&](const RunProgress& p) { fractions.push_back(p.fraction); };
  const RunSummary sa = run_category(in, a, cfg, watch);
  REQUIRE(sa.completed);
  // The progress fraction never goes back and ends at 1.
  REQUIRE(fractions.size() > 2);
  CHECK(std::is_sorted(fractions.begin(), fractions.end()));
  CHECK(fractions.front() == 0.0);
  CHECK(fractions.back() == doctest::Approx(1.0));
  CHECK(fs::exists(a / "run.json"));
  const nlohmann::json run = nlohmann::json::parse(slurp(a / "run.json"));
  CHECK(run["seed"] == 11);
  CHECK(run["counts"]["joints"] == sa.joints);
  CHECK(run["timing_seconds"].contains("grouping"));
  // The stage table: every stage in run order, shares summing to 1, pair-epochs where fits ran.
  std::vector<std::string> order = {"load", "grouping"};
  for (int it = 0; it < cfg.iteration.iterations; ++it)
    for (const char* t : {"rotation", "translation"}) order.push_back("it" + std::to_string(it) + "_" + t);
  order.push_back("resolve");
  REQUIRE(run["stages"].size() == order.size());
  REQUIRE(sa.stages.size() == order.size());
  double share = 0;
  for (size_t i = 0; i < order.size(); ++i) {
    const nlohmann::json& st = run["stages"][i];
    CAPTURE(order[i]);
    CHECK(st["stage"] == order[i]);
    CHECK(sa.stages[i].stage == order[i]);
    CHECK(st["seconds"].get<double>() >= 0);
    share += st["share"].get<double>();
    const bool fits = order[i] != "load" && order[i] != "resolve";
    CHECK((st["pair_epochs"].get<int64_t>() > 0) == fits);
    // a motion stage splits its seconds by phase; the phases fit inside the stage
    const bool motion = fits && order[i] != "grouping";
    CHECK(st.contains("parts") == motion);
    if (!motion) continue;
    double sum = 0;
    for (const char* phase : {"pre-align", "fit", "validation", "encoder"}) {
      CAPTURE(phase);
      REQUIRE(st["parts"].contains(phase));
      CHECK(st["parts"][phase].get<double>() >= 0);
      sum += st["parts"][phase].get<double>();
    }
    CHECK(sum <= st["seconds"].get<double>() + 1e-6);
    CHECK(sa.stages[i].parts.size() == 4);
  }
  CHECK(share == doctest::Approx(1.0));
  CHECK(run["stages"][1]["pair_epochs"] == run["grouping_pair_epochs"]);
  const std::string table = stage_table(sa.stages);
  CHECK(table.find("it0_rotation") != std::string::npos);
  CHECK(table.find("total") != std::string::npos);
  // a row per stage, one phase line per motion stage, the header and the total
  CHECK(std::count(table.begin(), table.end(), '\n') == int(order.size()) + 2 + 2 * cfg.iteration.iterations);
  CHECK(table.find("validation") != std::string::npos);
  int parts = 0;
  for (const auto& [name, text] : shape_files(a)) {
    const nlohmann::json s = nlohmann::json::parse(text);
    for (const auto& p : s["parts"]) {
      ++parts;
      const std::string t = p["type"];
      CHECK((t == "hinge" || t == "slider" || t == "static"));
      const Vec3d ax(p["axis"][0].get<double>(), p["axis"][1].get<double>(), p["axis"][2].get<double>());
      CHECK(ax.norm() == doctest::Approx(1).epsilon(1e-4));
      CHECK(p["range"][0].get<double>() <= 0);
      CHECK(p["range"][1].get<double>() >= 0);
      CHECK(p["gt"].contains("range_rebased"));
      CHECK(p["part_diag"].get<double>() > 0);
    }
    CHECK(s["parts"][0]["type"] == "static");  // part_zero: [C]'s part 0 forced static (G7)
  }
  CHECK(parts == sa.parts);

  // An existing run is refused without --resume / --force.
  CHECK_THROWS_AS(run_category(in, a, cfg), OutputExists);

  // Stop after two checkpoints (grouping, it0 rotation), then resume.
  const fs::path b = tmp.path / "b";
  RunOptions stop;
  stop.stop_after_checkpoints = 2;
  const RunSummary sb = run_category(in, b, cfg, stop);
  CHECK_FALSE(sb.completed);
  CHECK(sb.checkpoints_written == 2);
  CHECK(fs::exists(b / "checkpoints" / "grouping.json"));
  CHECK_FALSE(fs::exists(b / "shapes"));
  RunConfig other = cfg;
  other.seed = 12;
  RunOptions res;
  res.resume = true;
  // the configuration differs in a key only a new run may change: refused, naming it
  CHECK_THROWS_WITH_AS(run_category(in, b, other, res), doctest::Contains("seed 11 -> 12"), OutputExists);
  const RunSummary sr = run_category(in, b, cfg, res);
  REQUIRE(sr.completed);
  CHECK(sr.checkpoints_loaded == 2);
  REQUIRE(sr.stages.size() == sa.stages.size());  // the first session's stages are kept
  for (size_t i = 0; i < sr.stages.size(); ++i) CHECK(sr.stages[i].stage == sa.stages[i].stage);
  CHECK(sr.stages[1].pair_epochs == sa.stages[1].pair_epochs);
  CHECK(shape_files(b) == shape_files(a));
  // Same bits also in what the resumed run trained: the encoder states and every fit (a
  // parameter's heap alignment once changed the encoder's last bits).
  for (const auto& e : fs::directory_iterator(a / "checkpoints")) {
    const std::string name = e.path().filename().string();
    if (name == "timing.json") continue;
    CAPTURE(name);
    CHECK(slurp(e.path()) == slurp(b / "checkpoints" / name));
  }
  const auto [ci, cc] = checkpointed_run(b);
  CHECK(run_config_to_json(cc) == run_config_to_json(cfg));

  // A checkpoint written before a configuration key existed resumes with its default.
  {
    nlohmann::json stored = nlohmann::json::parse(slurp(b / "checkpoints" / "config.json"));
    REQUIRE(stored["config"]["motion"].contains("slider_box_axes"));
    stored["config"]["motion"].erase("slider_box_axes");
    write_file_durable(b / "checkpoints" / "config.json", stored.dump(1));
    const RunSummary so = run_category(in, b, cfg, res);
    CHECK(so.completed);
    CHECK(so.checkpoints_written == 0);
    CHECK(shape_files(b) == shape_files(a));
  }

  // Resolve settings may change on resume: the stored fits are resolved again, nothing is
  // re-fitted, and going back restores the first output.
  RunConfig strict = cfg;
  strict.resolve.range.valid_error = 1e-9;    // no validation target is valid,
  strict.resolve.range.best_quarter = false;  // nor spans the range
  const RunSummary ss = run_category(in, a, strict, res);
  REQUIRE(ss.completed);
  CHECK(ss.checkpoints_written == 0);
  CHECK(ss.checkpoints_loaded == 1 + 2 * cfg.iteration.iterations);
  for (const auto& [name, text] : shape_files(a)) {
    const nlohmann::json sh = nlohmann::json::parse(text);  // a range-for over a temporary's member dangles
    for (const auto& p : sh["parts"]) {
      CHECK(p["n_valid"] == 0);
      CHECK(p["range"][0].get<double>() == 0);
      CHECK(p["range"][1].get<double>() == 0);
    }
  }
  CHECK(run_category(in, a, cfg, res).completed);
  CHECK(shape_files(a) == shape_files(b));
}

// A checkpoint that does not fit the run (emptied, from a run with other joints, damaged) is
// refused with its file named, before anything is written; the intact run then resumes.
TEST_CASE("run_category: --resume refuses checkpoints that do not fit the run, naming them") {
  TempDir tmp;
  write_synthetic_collection(SynthCategory::kLaptop, 3, 5, tmp.path / "data");
  const fs::path in = tmp.path / "data" / "Laptop", out = tmp.path / "out", ck = out / "checkpoints";
  RunConfig cfg = tiny_config();
  cfg.iteration.iterations = 1;
  RunOptions stop;
  stop.stop_after_checkpoints = 3;  // grouping, it0_rotation, it0_translation
  REQUIRE_FALSE(run_category(in, out, cfg, stop).completed);
  const std::string grouping = slurp(ck / "grouping.json"), rot = slurp(ck / "it0_rotation.json");
  RunOptions res;
  res.resume = true;
  const auto refused = [&](const char* file, const std::string& text) {
    CAPTURE(file);
    write_file_durable(ck / file, text);
    CHECK_THROWS_WITH_AS(run_category(in, out, cfg, res), doctest::Contains(file), InputError);
    CHECK_FALSE(fs::exists(out / "run.json"));
    CHECK_FALSE(fs::exists(out / "shapes"));
  };
  refused("it0_rotation.json", R"({"joints": []})");
  nlohmann::json j = nlohmann::json::parse(rot);
  j["joints"].erase(j["joints"].begin());  // one joint fewer: another run's
  refused("it0_rotation.json", j.dump());
  j = nlohmann::json::parse(rot);
  j["joints"][0]["group"][1] = 99;  // a target that is not a joint of this run
  refused("it0_rotation.json", j.dump());
  refused("it0_rotation.json", R"({"joints": [{"axis": "up"}]})");
  write_file_durable(ck / "it0_rotation.json", rot);
  j = nlohmann::json::parse(grouping);
  j["n"] = j["n"].get<int>() + 2;
  refused("grouping.json", j.dump());
  j = nlohmann::json::parse(grouping);
  j["clusters"][0][0] = -1;
  refused("grouping.json", j.dump());
  write_file_durable(ck / "grouping.json", grouping);
  CHECK(run_category(in, out, cfg, res).completed);

  // ukmd-eval over the finished run: a missing, damaged or axis-less shape file is an error
  // that names it, not a silently smaller table.
  const std::vector<fs::path> outs{out};
  CHECK_NOTHROW(evaluate_runs(outs));
  const auto files = shape_files(out);
  REQUIRE_FALSE(files.empty());
  const auto& [name, text] = *files.begin();
  const fs::path f = out / "shapes" / name;
  fs::remove(f);
  CHECK_THROWS_WITH_AS(evaluate_runs(outs), doctest::Contains("counts"), InputError);
  write_file_durable(f, text.substr(0, text.size() / 2));
  CHECK_THROWS_WITH(evaluate_runs(outs), doctest::Contains(name.c_str()));
  nlohmann::json sh = nlohmann::json::parse(text);
  for (auto& p : sh["parts"]) p["type"] = "hinge", p["axis"] = {0.0, 0.0, 0.0};
  write_file_durable(f, sh.dump());
  CHECK_THROWS_WITH_AS(evaluate_runs(outs), doctest::Contains("zero length"), InputError);
}

TEST_CASE("run_category: input that does not load leaves no run behind") {
  TempDir tmp;
  const fs::path out = tmp.path / "out";
  CHECK_THROWS_AS(run_category(tmp.path / "missing", out, tiny_config()), InputError);
  CHECK_FALSE(fs::exists(out / "checkpoints"));
  // so a correct run into the same folder is not refused
  write_synthetic_collection(SynthCategory::kLaptop, 2, 5, tmp.path / "data");
  CHECK(run_category(tmp.path / "data" / "Laptop", out, tiny_config()).completed);
}

TEST_CASE("run_categories: a folder of categories, one failing, stop and resume, evaluation over the sweep") {
  TempDir tmp;
  const fs::path data = tmp.path / "data";
  write_synthetic_collection(SynthCategory::kLaptop, 3, 5, data);
  // a second category folder (its own shapes under another folder name)
  write_synthetic_collection(SynthCategory::kLaptop, 2, 5, tmp.path / "more");
  fs::rename(tmp.path / "more" / "Laptop", data / "Box");
  // A category whose only object has a malformed mobility_v2.json: no shape loads.
  fs::create_directories(data / "Broken" / "obj1");
  testing::write_text(data / "Broken" / "obj1" / "mobility_v2.json", "[{");
  REQUIRE(category_folders(data).size() == 3);
  CHECK(category_folders(data / "Laptop").empty());
  const RunConfig cfg = tiny_config();

  const fs::path a = tmp.path / "a";
  const auto ra = run_categories(data, a, cfg, {});
  REQUIRE(ra.size() == 3);
  CHECK(ra[0].name == "Box");
  CAPTURE(ra[0].error);
  CHECK(ra[1].name == "Broken");
  CHECK_FALSE(ra[1].completed);
  CHECK(ra[1].error.find("no loadable shape") != std::string::npos);
  CHECK_FALSE(fs::exists(a / "Broken" / "checkpoints"));
  CHECK(ra[0].completed);
  CHECK(ra[2].completed);
  CHECK(fs::exists(a / "Laptop" / "run.json"));
  const auto sw = sweep_input(a);
  REQUIRE(sw);
  CHECK(sw->categories == std::vector<std::string>{"Box", "Broken", "Laptop"});
  CHECK_FALSE(sweep_input(a / "Laptop"));
  CHECK_THROWS_AS(run_categories(data, tmp.path / "x", cfg, {}, {"Chair"}), InputError);

  // Stopped after 3 checkpoints (Box's grouping and it0 of both types), then resumed: the same
  // shapes as the uninterrupted sweep.
  const fs::path b = tmp.path / "b";
  RunOptions stop;
  stop.stop_after_checkpoints = 3;
  const auto rb = run_categories(data, b, cfg, stop, {"Box", "Laptop"});
  REQUIRE(rb.size() == 2);
  CHECK_FALSE(rb[0].completed);
  CHECK_FALSE(fs::exists(b / "Laptop"));
  RunOptions res;
  res.resume = true;
  const auto rr = run_categories(data, b, cfg, res, {"Box", "Laptop"});
  CHECK(rr[0].completed);
  CHECK(rr[1].completed);
  CHECK(rr[0].summary.checkpoints_loaded == 3);
  CHECK(shape_files(b / "Box") == shape_files(a / "Box"));
  CHECK(shape_files(b / "Laptop") == shape_files(a / "Laptop"));

  // ukmd-eval over the sweep folder evaluates its completed categories.
  const std::vector<fs::path> outs{a};
  const nlohmann::json rep = evaluate_runs(outs);
  std::set<std::string> cats;
  for (const auto& r : rep["rows"]) cats.insert(r["category"].get<std::string>());
  CHECK(cats == std::set<std::string>{"Laptop", "Mean"});
  CHECK(rep["rows"].size() == 3 * 4);  // two categories and the mean, four variants each
  for (const auto& r : rep["rows"]) CHECK(r["seconds"].get<double>() > 0);
}

// The progress model against stage times measured on Bucket (47 joints, 2 threads): each ratio
// of one stage's time to another's is predicted within a factor of 2.
TEST_CASE("run_step_work: stage weights follow the measured stage times") {
  auto ratio = [](const StepWork& a, const StepWork& b) { return a.total() / b.total(); };
  auto within2 = [](double model, double measured) { return model > measured / 2 && model < measured * 2; };
  const RunConfig fast = RunConfig::make("fast");
  const auto wf = run_step_work(fast, 47);
  REQUIRE(wf.size() == size_t(1 + 2 * fast.iteration.iterations));
  CHECK(wf[1].encoder == 0);  // it 0 trains no encoder (G11)
  CHECK(wf[3].encoder > 0);
  // fast (coarse phases with stops, the last 200 epochs at full resolution, cached
  // pre-alignments, 7-partial path terms): grouping 3.1 s, it0 rotation 38.6 s, it0
  // translation 16.0 s, it1 rotation 37.4 s
  CHECK(within2(ratio(wf[1], wf[0]), 38.6 / 3.1));
  CHECK(within2(ratio(wf[2], wf[1]), 16.0 / 38.6));
  CHECK(within2(ratio(wf[3], wf[1]), 37.4 / 38.6));
  // paper: grouping 918 s, it0 rotation 1461 s, it0 translation 561 s, it1 rotation 1603 s
  // and translation 706 s (each with its encoder training, about 145 s)
  const RunConfig paper = RunConfig::make("paper");
  const auto wp = run_step_work(paper, 47);
  REQUIRE(wp.size() == size_t(1 + 2 * paper.iteration.iterations));
  CHECK(within2(ratio(wp[1], wp[0]), 1461.0 / 918.0));
  CHECK(within2(ratio(wp[2], wp[1]), 561.0 / 1461.0));
  CHECK(within2(wp[3].encoder / wp[1].total(), 145.0 / 1461.0));
  CHECK(within2(ratio(wp[4], wp[2]), 706.0 / 561.0));
}

// The method unsupervised, at the sizes of `ukmd-run --demo` (fast profile): 4 synthetic
// laptops, 8 joints (each part once as the moving one). Asserted: every lid's motion type
// comes out hinge with its axis within 3 degrees, and each shape gets one moving and one
// static part. NOT asserted: which of the two is the static one. For a two-part shape the
// relative motion is symmetric, and §6.5 decides from confidences and part sizes, which are
// alike for base and lid; measured on 5 laptops the base was called the moving part in 3
// (type accuracy 0.40; the paper reports 0.53 on Laptop for the same reason).
TEST_CASE("run_category: demo-sized synthetic laptops, lids found as hinges with axes within 3 degrees") {
  TempDir tmp;
  write_synthetic_collection(SynthCategory::kLaptop, 4, 3, tmp.path / "data");
  RunConfig cfg = RunConfig::make("fast");
  apply_demo_sizes(cfg);
  cfg.seed = 3;
  const fs::path out = tmp.path / "out";
  const RunSummary s = run_category(tmp.path / "data" / "Laptop", out, cfg);
  REQUIRE(s.completed);
  REQUIRE(s.joints == 8);
  const std::vector<fs::path> outs{out};
  MESSAGE(evaluation_markdown(evaluate_runs(outs)));
  int lids = 0;
  for (const auto& [name, text] : shape_files(out)) {
    const std::string& file = name;  // clang 14 cannot capture a structured binding
    const nlohmann::json sh = nlohmann::json::parse(text);
    int moving = 0;
    for (const auto& p : sh["parts"]) {
      moving += p["type"] != "static";
      if (p["gt"]["type"] != "hinge") continue;
      ++lids;
      CAPTURE(file);
      CHECK(p["motion"] == "hinge");
      const auto v = [&](const char* k, const nlohmann::json& j) {
        return Vec3d(j[k][0].get<double>(), j[k][1].get<double>(), j[k][2].get<double>());
      };
      CHECK(axis_error_deg(v("axis", p), v("axis", p["gt"])) < 3.0);
    }
    CHECK(moving == 1);
  }
  CHECK(lids == 4);
  // The range cut (range_clearance) only narrows, and here it narrows: resolved again without
  // it, every range holds the one with it, some strictly (a lid closing through its base), and
  // every type, axis and trust is the same.
  REQUIRE(cfg.resolve.range_clearance > 0);
  const auto cut = shape_files(out);
  RunConfig uncut = cfg;
  uncut.resolve.range_clearance = 0;
  RunOptions resume;
  resume.resume = true;
  REQUIRE(run_category(tmp.path / "data" / "Laptop", out, uncut, resume).completed);
  const auto wide = shape_files(out);
  REQUIRE(wide.size() == cut.size());
  int narrower = 0;
  for (const auto& [name, text] : cut) {
    const nlohmann::json c = nlohmann::json::parse(text), w = nlohmann::json::parse(wide.at(name));
    REQUIRE(c["parts"].size() == w["parts"].size());
    for (size_t i = 0; i < c["parts"].size(); ++i) {
      const nlohmann::json &pc = c["parts"][i], &pw = w["parts"][i];
      CHECK(pc["type"] == pw["type"]);
      CHECK(pc["axis"] == pw["axis"]);
      CHECK(pc["trust"] == pw["trust"]);
      const double clo = pc["range"][0].get<double>(), chi = pc["range"][1].get<double>();
      const double wlo = pw["range"][0].get<double>(), whi = pw["range"][1].get<double>();
      CHECK(wlo <= clo);
      CHECK(chi <= whi);
      narrower += (wlo < clo || chi < whi);
    }
  }
  CHECK(narrower > 0);
}
