// Fuzzes the shape-result reader (pipeline/output/shape_result.h), which ukmd-eval and ukmd-export use
// on shapes/<id>.json: what is read writes out and reads back to the same text, and every
// moving part has an axis of non-zero length.
#include "fuzz.h"

#include "ukmd/pipeline/output/shape_result.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ukmd;
  using namespace ukmd::pipeline;
  ShapeResult s;
  if (!fuzz::reads("7119.json", [&] { s = parse_shape_result(fuzz::text_of(data, size), "7119.json"); })) return 0;
  for (const PartResult& p : s.parts)
    fuzz::fuzz_assert(p.type == MotionType::kStatic || p.axis.norm() > 0, "a moving part has an axis");
  const std::string again = shape_result_json(s);
  fuzz::fuzz_assert(shape_result_json(parse_shape_result(again, "7119.json")) == again, "round trip");
  return 0;
}
