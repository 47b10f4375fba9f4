// Fuzzes the model-state reader (nn/state_io.h) that loads an encoder checkpoint
// (it<i>_<type>.encoder), against a small fixed model: any bytes are loaded or refused naming
// the file, and a refused load leaves the model as it was.
#include "fuzz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ukmd;
  fuzz::StateModel model;
  const std::vector<nn::StateEntry<float>> entries = model.entries();
  const std::vector<unsigned char> bytes(data, data + size);
  if (fuzz::reads("it1_rotation.encoder", [&] {
        nn::parse_state(bytes, "it1_rotation.encoder", std::span<const nn::StateEntry<float>>(entries));
      }))
    return 0;
  for (float v : model.w) fuzz::fuzz_assert(v == 1.0f, "a refused load leaves the model unchanged");
  for (float v : model.b) fuzz::fuzz_assert(v == 2.0f, "a refused load leaves the model unchanged");
  return 0;
}
