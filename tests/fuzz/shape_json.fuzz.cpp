// Fuzzes the readers of a PartNet-Mobility folder's JSON files (pipeline/load/mobility.h):
// mobility_v2.json (both unknown-joint policies), result.json and meta.json, each on every
// input. What is read holds finite axes and ranges.
#include "fuzz.h"

#include <cmath>

#include "ukmd/pipeline/load/mobility.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ukmd;
  using namespace ukmd::pipeline;
  const std::string_view text = fuzz::text_of(data, size);
  for (bool unknown_as_static : {false, true}) {
    std::vector<MobilityEntry> entries;
    if (!fuzz::reads("mobility_v2.json",
                     [&] { entries = parse_mobility(text, "mobility_v2.json", unknown_as_static); }))
      continue;
    for (const MobilityEntry& e : entries) {
      fuzz::fuzz_assert(e.gt.axis.allFinite() && e.gt.center.allFinite(), "finite axis and pivot");
      fuzz::fuzz_assert(std::isfinite(e.gt.min) && std::isfinite(e.gt.max), "finite range");
      fuzz::fuzz_assert(!e.gt.movable() || std::abs(e.gt.axis.norm() - 1) < 1e-6, "a moving part's axis is a unit");
    }
  }
  fuzz::reads("result.json", [&] { parse_result_objs(text, "result.json"); });
  fuzz::reads("meta.json", [&] { parse_meta_category(text, "meta.json"); });
  return 0;
}
