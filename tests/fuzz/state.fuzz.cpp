// Fuzzes the model-state reader (nn/state_io.h) that loads an encoder checkpoint
// (it<i>_<type>.encoder), against a small fixed model: any bytes are loaded or refused naming
// the file, and a refused load leaves the model as it was.
#include "fuzz.h"

#include <vector>

#include "ukmd/nn/state_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ukmd;
  std::vector<float> w(6, 1.0f), b(3, 2.0f), mean(3, 0.0f);
  ad::Shape sw, sb;
  sw.rank = 2, sw.dims[0] = 2, sw.dims[1] = 3;
  sb.rank = 1, sb.dims[0] = 3;
  const std::vector<nn::StateEntry<float>> entries = {
      {"fc.w", sw, w.data()}, {"fc.b", sb, b.data()}, {"bn.mean", sb, mean.data()}};
  const std::vector<unsigned char> bytes(data, data + size);
  if (fuzz::reads("it1_rotation.encoder", [&] {
        nn::parse_state(bytes, "it1_rotation.encoder", std::span<const nn::StateEntry<float>>(entries));
      }))
    return 0;
  for (float v : w) fuzz::fuzz_assert(v == 1.0f, "a refused load leaves the model unchanged");
  for (float v : b) fuzz::fuzz_assert(v == 2.0f, "a refused load leaves the model unchanged");
  return 0;
}
