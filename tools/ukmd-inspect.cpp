// ukmd-inspect: load a PartNet-Mobility category folder (pipeline/METHOD.md §1-§2) and report what was
// loaded (shapes, parts, joints, joint types), what was dropped and why, and how long it took.
//   ukmd-inspect <category folder> [--json] [--pose-level N] [--seed S] [--threads T] ...
// A folder of category folders (e.g. data/partnet-mobility) gives one summary row per category.
// Exit codes: 0 loaded, 1 nothing loadable / bad input, 2 bad usage.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "ukmd/engine/file.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/pipeline/load/dataset.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace ukmd::pipeline;

namespace {

struct Summary {
  std::string name;
  int folders = 0, shapes = 0, parts = 0, joints = 0, rot = 0, trans = 0, stat = 0;
  int wrapped = 0, screw = 0, no_limit = 0, carrying = 0;  // G30 / G29 notes over kept parts
  std::map<std::string, int> shape_drops, part_drops;
  double seconds = 0;
  std::string error;
};

Summary summarise(const std::string& name, const Dataset& ds) {
  Summary s;
  s.name = name;
  s.folders = ds.stats.folders;
  s.shapes = static_cast<int>(ds.shapes.size());
  for (const Shape& sh : ds.shapes) {
    s.parts += static_cast<int>(sh.parts.size());
    for (const Part& p : sh.parts) {
      s.wrapped += p.gt.limit_wrapped;
      s.screw += p.gt.screw;
      s.no_limit += p.gt.no_limit;
      s.carrying += !p.carried.empty();
    }
  }
  s.joints = static_cast<int>(ds.joints.size());
  for (const Joint& j : ds.joints) {
    if (j.gt.type == MotionType::kRotation) ++s.rot;
    else if (j.gt.type == MotionType::kTranslation) ++s.trans;
    else ++s.stat;
  }
  for (const Drop& d : ds.drops) ++(d.part < 0 ? s.shape_drops : s.part_drops)[std::string(to_string(d.reason))];
  s.seconds = ds.stats.seconds;
  return s;
}

json dataset_json(const Dataset& ds, const Summary& s, int threads) {
  json j;
  j["folder"] = ds.root.string();
  j["category"] = ds.category;
  j["threads"] = threads;
  j["seconds"] = s.seconds;
  j["counts"] = {{"folders", s.folders}, {"shapes", s.shapes},     {"parts", s.parts}, {"joints", s.joints},
                 {"rotation", s.rot},    {"translation", s.trans}, {"static", s.stat}};
  j["notes"] = {{"wrapped_hinge_limits", s.wrapped},
                {"screw_sliders", s.screw},
                {"no_limit_hinges", s.no_limit},
                {"parts_carrying_others", s.carrying}};
  j["shape_drops"] = s.shape_drops;
  j["part_drops"] = s.part_drops;
  json shapes = json::array();
  for (const Shape& sh : ds.shapes) {
    json parts = json::array();
    for (const Part& p : sh.parts)
      parts.push_back({{"id", p.id},
                       {"mobility_index", p.mobility_index},
                       {"name", p.name},
                       {"joint", p.joint},
                       {"type", std::string(motion_name(p.gt.type))},
                       {"root", p.is_root},
                       {"pose_offset", p.gt.pose_offset},
                       {"carried", p.carried}});
    json edges = json::array();
    for (int32_t a = 0; a < sh.graph.size(); ++a)
      for (int32_t b : sh.graph.adj[a])
        if (a < b) edges.push_back({a, b});
    json joints = json::array();
    for (int32_t k = 0; k < sh.num_joints; ++k) {
      const Joint& jt = ds.joints[sh.first_joint + k];
      joints.push_back({{"index", jt.index},
                        {"part", jt.part_id},
                        {"moving", jt.mov_part_indices},
                        {"base", jt.base_part_indices},
                        {"mov_comps", jt.mov_comp_count},
                        {"base_comps", jt.base_comp_count},
                        {"contact_threshold", jt.contact_threshold}});
    }
    shapes.push_back({{"id", sh.id},
                      {"mobility_parts", sh.num_mobility_parts},
                      {"parts", parts},
                      {"edges", edges},
                      {"cut_parts", sh.cut_parts},
                      {"joints", joints}});
  }
  j["shapes"] = shapes;
  json drops = json::array();
  for (const Drop& d : ds.drops)
    drops.push_back(
        {{"shape", d.shape_id}, {"part", d.part}, {"reason", std::string(to_string(d.reason))}, {"detail", d.detail}});
  j["drops"] = drops;
  return j;
}

std::string join_counts(const std::map<std::string, int>& m) {
  std::ostringstream os;
  bool first = true;
  for (const auto& [k, v] : m) {
    os << (first ? "" : ", ") << k << " " << v;
    first = false;
  }
  return first ? "-" : os.str();
}

// The command line.
struct InspectArgs {
  std::string folder, out_file, pre_graph = "sampled";
  bool as_json = false, list_drops = false, up_rotation = false, list_shapes = false;
  int threads = 0;
  LoadConfig cfg;
};

void add_options(CLI::App& app, InspectArgs& a) {
  app.add_option("folder", a.folder, "category folder (<Category>/<id>/...) or a folder of them")->required();
  app.add_flag("--json", a.as_json, "print the full report as JSON");
  app.add_option("-o,--output", a.out_file, "write the report to this file (atomically) instead of stdout");
  app.add_option("--pose-level", a.cfg.pose_level, "pose variation level 0..5 (pipeline/METHOD.md §1.5)")
      ->check(CLI::Range(0, 5));
  app.add_option("--seed", a.cfg.seed, "random seed");
  app.add_option("--threads", a.threads, "worker threads (0: all cores)")->check(CLI::Range(0, ukmd::kMaxThreads));
  app.add_option("--category", a.cfg.category, "expected meta.json model_cat (default: any)");
  app.add_option("--pre-graph", a.pre_graph, "pose-variation graph: sampled | sstk")
      ->check(CLI::IsMember({"sampled", "sstk"}));
  app.add_flag("--up-rotation", a.up_rotation, "randomly rotate each shape about +Y (G3)");
  app.add_flag("--drops", a.list_drops, "list every drop with its detail");
  app.add_flag("--shapes", a.list_shapes, "list every loaded shape");
}

std::string summary_row(const Summary& s, const std::string& shape_drops) {
  char line[512];
  std::snprintf(line, sizeof line, "%-18s %7d %6d %5d %6d %4d %4d %4d %8.2f  %s | %s\n", s.name.c_str(), s.folders,
                s.shapes, s.parts, s.joints, s.rot, s.trans, s.stat, s.seconds, shape_drops.c_str(),
                join_counts(s.part_drops).c_str());
  return line;
}

void add_to(Summary& total, const Summary& s) {
  total.folders += s.folders;
  total.shapes += s.shapes;
  total.parts += s.parts;
  total.joints += s.joints;
  total.rot += s.rot;
  total.trans += s.trans;
  total.stat += s.stat;
  total.seconds += s.seconds;
  for (const auto& [k, v] : s.shape_drops) total.shape_drops[k] += v;
  for (const auto& [k, v] : s.part_drops) total.part_drops[k] += v;
}

// A folder of category folders: one row per category and a total (or the JSON of each); a
// category that does not load gets its error and the others go on.
std::string categories_report(const std::vector<fs::path>& cats, const InspectArgs& a, int nt) {
  json all = json::array();
  char line[512];
  std::snprintf(line, sizeof line, "%-18s %7s %6s %5s %6s %4s %4s %4s %8s  %s | %s\n", "category", "folders", "shapes",
                "parts", "joints", "rot", "tra", "sta", "seconds", "shape drops", "part drops");
  std::ostringstream text;
  text << line;
  Summary total;
  total.name = "total";
  for (const fs::path& c : cats) {
    Summary s;
    try {
      const Dataset ds = load_dataset(c, a.cfg);
      s = summarise(c.filename().string(), ds);
      if (a.as_json) all.push_back(dataset_json(ds, s, nt));
    } catch (const ukmd::InputError& e) {
      s.name = c.filename().string();
      s.error = e.what();
      if (a.as_json) all.push_back({{"folder", c.string()}, {"error", s.error}});
    }
    text << summary_row(s, s.error.empty() ? join_counts(s.shape_drops) : "nothing loadable");
    add_to(total, s);
  }
  text << summary_row(total, join_counts(total.shape_drops)) << "threads " << nt << ", pose level " << a.cfg.pose_level
       << ", seed " << a.cfg.seed << "\n";
  return a.as_json ? all.dump(1) + "\n" : text.str();
}

// One category folder: its counts, drops and notes (or its JSON), with --shapes and --drops lists.
std::string category_report(const InspectArgs& a, int nt) {
  const Dataset ds = load_dataset(a.folder, a.cfg);
  const Summary s = summarise(ds.category, ds);
  if (a.as_json) return dataset_json(ds, s, nt).dump(1) + "\n";
  std::ostringstream text;
  text << "folder      " << a.folder << "\n"
       << "category    " << ds.category << "\n"
       << "folders     " << s.folders << "\n"
       << "shapes      " << s.shapes << "\n"
       << "parts       " << s.parts << "\n"
       << "joints      " << s.joints << " (rotation " << s.rot << ", translation " << s.trans << ", static " << s.stat
       << ")\n"
       << "shape drops " << join_counts(s.shape_drops) << "\n"
       << "part drops  " << join_counts(s.part_drops) << "\n"
       << "notes       " << s.no_limit << " noLimit hinges, " << s.wrapped << " wrapped hinge limits (G30), " << s.screw
       << " screw sliders (G29), " << s.carrying << " parts carrying others in pose variation\n"
       << "load time   " << s.seconds << " s at " << nt << " thread(s), pose level " << a.cfg.pose_level << ", seed "
       << a.cfg.seed << "\n";
  if (a.list_shapes)
    for (const Shape& sh : ds.shapes) {
      text << "  " << sh.id << ": " << sh.parts.size() << "/" << sh.num_mobility_parts << " parts;";
      for (const Part& p : sh.parts)
        text << " " << p.id << ":" << p.name << "(" << motion_name(p.gt.type) << (p.is_root ? ",root" : "") << ")";
      text << "\n";
    }
  if (a.list_drops)
    for (const Drop& d : ds.drops)
      text << "  drop " << d.shape_id << (d.part >= 0 ? " part " + std::to_string(d.part) : std::string()) << " "
           << to_string(d.reason) << ": " << d.detail << "\n";
  return text.str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Load a PartNet-Mobility category folder and report shapes, joints and drops"};
  InspectArgs a;
  add_options(app, a);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help is success; any other parse error is bad usage
  }
  a.cfg.random_up_rotation = a.up_rotation;
  a.cfg.pre_graph = a.pre_graph == "sstk" ? PreGraphMethod::kSstkMesh : PreGraphMethod::kSampled;
  a.cfg.keep_meshes = false;
  ukmd::set_num_threads(a.threads);
  const int nt = ukmd::num_threads();
  try {
    const auto cats = category_folders(a.folder);
    const std::string report = cats.empty() ? category_report(a, nt) : categories_report(cats, a, nt);
    if (a.out_file.empty()) std::cout << report;
    else ukmd::write_file_durable(a.out_file, report);
    return 0;
  } catch (const std::exception& e) {  // InputError included: both name the file or field
    std::cerr << "ukmd-inspect: " << e.what() << "\n";
    return 1;
  }
}
