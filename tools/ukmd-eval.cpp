// ukmd-eval: pipeline/METHOD.md §7 metrics of ukmd-run output folders (see pipeline/output/evaluate.h).
//   ukmd-eval <out> [<out> ...] [--format md|csv|json] [-o <file>]
// Per folder (category): the released code's numbers (all shapes, GT ranges not rebased), the
// corrected ones (rebased by the pose offset) and both on the test 40 % of the seeded split;
// then the mean over folders; the paper's figures (§7.1) beside each row.
// Exit codes: 0 done, 1 unreadable or malformed output folder, 2 bad usage.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "ukmd/pipeline/output/evaluate.h"

namespace fs = std::filesystem;
using namespace ukmd::pipeline;

int main(int argc, char** argv) {
  CLI::App app{"ukmd-eval: evaluate ukmd-run outputs against their ground truth"};
  std::vector<std::string> outs;
  std::string format = "md", file;
  app.add_option("outs", outs, "ukmd-run output folders")->required();
  app.add_option("--format", format, "md | csv | json")
      ->capture_default_str()
      ->check(CLI::IsMember({"md", "csv", "json"}));
  app.add_option("-o,--output", file, "write here instead of stdout");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    std::vector<fs::path> paths(outs.begin(), outs.end());
    const nlohmann::json rep = evaluate_runs(paths);
    const std::string text = format == "md"    ? evaluation_markdown(rep)
                             : format == "csv" ? evaluation_csv(rep)
                                               : rep.dump(1) + "\n";
    if (file.empty()) {
      std::fputs(text.c_str(), stdout);
    } else {
      std::ofstream f(file);
      if (!f) throw std::runtime_error("cannot write " + file);
      f << text;
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ukmd-eval: %s\n", e.what());
    return 1;
  }
}
