// ukmd-gen: write seeded synthetic part-segmented collections in the PartNet-Mobility layout
// (see ukmd/pipeline/load/synthetic.h) for tests and demos:
//   ukmd-gen --category cabinet|laptop|box|bucket|all --count N --seed S -o DIR
// writes DIR/<ModelCat>/<id>/{meta.json,result.json,mobility_v2.json,textured_objs/*.obj}, each
// object folder atomically. Exit codes: 0 written, 1 I/O error, 2 bad usage.
#include <iostream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "ukmd/pipeline/load/synthetic.h"

using namespace ukmd::pipeline;

int main(int argc, char** argv) {
  CLI::App app{"Write seeded synthetic PartNet-Mobility-style categories"};
  std::string category = "all", out;
  int count = 10;
  uint64_t seed = 0;
  app.add_option("--category", category, "cabinet | laptop | box | bucket | all")
      ->check(CLI::IsMember({"cabinet", "laptop", "box", "bucket", "all"}));
  app.add_option("--count", count, "shapes per category")->check(CLI::Range(1, 9999));
  app.add_option("--seed", seed, "random seed");
  app.add_option("-o,--output", out, "output folder")->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help is success; any other parse error is bad usage
  }
  std::vector<SynthCategory> cats;
  if (category == "all") cats.assign(std::begin(kAllSynthCategories), std::end(kAllSynthCategories));
  else cats.push_back(synth_category_from_string(category));
  try {
    for (SynthCategory c : cats) {
      const auto shapes = write_synthetic_collection(c, count, seed, out);
      size_t entries = 0;
      for (const auto& s : shapes) entries += s.entries.size();
      std::cout << to_string(c) << ": " << shapes.size() << " shapes, " << entries << " parts -> " << out << "/"
                << model_cat(c) << "\n";
    }
  } catch (const std::exception& e) {
    std::cerr << "ukmd-gen: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
