// Fuzzes the checkpoint readers (pipeline/run/checkpoint.h) and the run configuration reader
// (run_config.h), each on every input. The joint count a grouping or stage reader is given
// is the one the text itself claims, so the checks past the count are reached too. What is
// read writes out and reads back to the same text.
#include "fuzz.h"

#include <nlohmann/json.hpp>

#include "ukmd/pipeline/run/checkpoint.h"

namespace {

// The joint count the text claims ("n", or the length of "joints"); -1 when it claims none.
int32_t claimed_joints(std::string_view text) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_object()) return -1;
  if (j.contains("n") && j["n"].is_number_integer()) return j["n"].get<int32_t>();
  if (j.contains("joints") && j["joints"].is_array()) return int32_t(j["joints"].size());
  return -1;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ukmd;
  using namespace ukmd::pipeline;
  const std::string_view text = fuzz::text_of(data, size);
  RunCheckpoint r;
  if (fuzz::reads("config.json", [&] { r = parse_run_checkpoint(text, "config.json"); })) {
    const std::string again = run_checkpoint_json(r);
    fuzz::fuzz_assert(run_checkpoint_json(parse_run_checkpoint(again, "config.json")) == again, "config round trip");
  }
  // A --config file: keys over a profile's defaults, then validated, as ukmd-run reads it.
  try {
    RunConfig c = RunConfig::make("fast");
    apply_run_config_json(nlohmann::json::parse(text), c);
    c.validate();
  } catch (const nlohmann::json::exception&) {
  } catch (const std::invalid_argument&) {}
  const int32_t n = claimed_joints(text);
  if (n < 0 || n > 4096) return 0;
  Grouping g;
  if (fuzz::reads("grouping.json", [&] { g = parse_grouping_checkpoint(text, n, "grouping.json"); })) {
    const std::string again = grouping_checkpoint_json(g);
    fuzz::fuzz_assert(grouping_checkpoint_json(parse_grouping_checkpoint(again, n, "grouping.json")) == again,
                      "grouping round trip");
  }
  for (MotionType t : {MotionType::kRotation, MotionType::kTranslation}) {
    StageCheckpoint s;
    if (!fuzz::reads("it0.json", [&] { s = parse_stage_checkpoint(text, t, {}, n, "it0.json"); })) continue;
    for (const TypeAnnotation& a : s.joints) fuzz::fuzz_assert(a.range.lo <= a.range.hi, "a range is ordered");
    const std::string again = stage_checkpoint_json(s);
    fuzz::fuzz_assert(stage_checkpoint_json(parse_stage_checkpoint(again, t, {}, n, "it0.json")) == again,
                      "stage round trip");
  }
  return 0;
}
