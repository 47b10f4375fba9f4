// A sweep over a folder of categories (run.h run_categories).
#include <algorithm>
#include <fstream>

#include <nlohmann/json.hpp>

#include "ukmd/engine/file.h"
#include "ukmd/pipeline/run/run.h"

namespace ukmd::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json sweep_json(const fs::path& root, const std::vector<CategoryOutcome>& cats) {
  json c = json::array();
  for (const CategoryOutcome& o : cats) {
    json e = {{"name", o.name}, {"out", o.name}, {"completed", o.completed}};
    if (!o.error.empty()) e["error"] = o.error;
    if (o.completed) e["shapes"] = o.summary.shapes, e["joints"] = o.summary.joints, e["seconds"] = o.summary.seconds;
    c.push_back(std::move(e));
  }
  return {{"input", fs::absolute(root).lexically_normal().string()}, {"categories", c}};
}

}  // namespace

std::optional<SweepInput> sweep_input(const fs::path& out) {
  const fs::path p = out / "sweep.json";
  if (!fs::exists(p)) return std::nullopt;
  std::ifstream f(p);
  try {
    const json j = json::parse(f);
    SweepInput s{fs::path(j.at("input").get<std::string>()), {}};
    for (const json& c : j.at("categories")) s.categories.push_back(c.at("name").get<std::string>());
    return s;
  } catch (const json::exception& e) {
    throw InputError("[pipeline] malformed " + p.string() + ": " + e.what());
  }
}

std::vector<CategoryOutcome> run_categories(const fs::path& root, const fs::path& out, const RunConfig& cfg,
                                            const RunOptions& opt, const std::vector<std::string>& only) {
  cfg.validate();
  std::vector<fs::path> dirs = category_folders(root);
  if (dirs.empty()) throw InputError("[pipeline] " + root.string() + " holds no category folders");
  if (!only.empty()) {
    std::vector<fs::path> picked;
    for (const std::string& name : only) {
      auto it = std::find_if(dirs.begin(), dirs.end(), [&](const fs::path& d) { return d.filename() == name; });
      if (it == dirs.end()) throw InputError("[pipeline] " + root.string() + " has no category '" + name + "'");
      picked.push_back(*it);
    }
    dirs = std::move(picked);
  }
  std::vector<CategoryOutcome> res;
  for (const fs::path& d : dirs) res.push_back({d.filename().string(), out / d.filename(), false, {}, {}});
  fs::create_directories(out);
  write_file_durable(out / "sweep.json", sweep_json(root, res).dump(1));
  int stops_left = opt.stop_after_checkpoints;
  for (size_t i = 0; i < res.size(); ++i) {
    CategoryOutcome& o = res[i];
    RunOptions o_opt = opt;
    o_opt.stop_after_checkpoints = stops_left;
    const std::string label = o.name + " " + std::to_string(i + 1) + "/" + std::to_string(res.size());
    if (opt.progress)
      o_opt.progress = [&](const RunProgress& p) {
        RunProgress q = p;
        q.category = label;
        opt.progress(q);
      };
    if (opt.log) o_opt.log = [&](const std::string& s) { opt.log(o.name + ": " + s); };
    try {
      o.summary = run_category(dirs[i], o.out, cfg, o_opt);
      o.completed = o.summary.completed;
    } catch (const OutputExists&) {
      throw;  // the whole sweep's output policy: not one category's problem
    } catch (const std::exception& e) {
      o.error = e.what();
      if (opt.log) opt.log(o.name + ": failed: " + o.error);
    }
    write_file_durable(out / "sweep.json", sweep_json(root, res).dump(1));
    if (stops_left >= 0) {  // the test hook counts checkpoints over the whole sweep
      stops_left -= o.summary.checkpoints_written;
      if (stops_left <= 0 || (o.error.empty() && !o.completed)) break;
    }
  }
  return res;
}

}  // namespace ukmd::pipeline
