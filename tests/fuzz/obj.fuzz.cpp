// Fuzzes the OBJ parser (engine/mesh.h parse_obj): any text is read or refused naming the file;
// what is read is a mesh every consumer accepts (finite vertices, indices in range).
#include "fuzz.h"

#include "ukmd/engine/mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ukmd;
  Mesh m;
  if (!fuzz::reads("part.obj", [&] { m = parse_obj(fuzz::text_of(data, size), "part.obj"); })) return 0;
  fuzz::fuzz_assert(m.V.allFinite(), "vertices are finite");
  fuzz::fuzz_assert(m.F.size() == 0 || (m.F.minCoeff() >= 0 && m.F.maxCoeff() < m.V.rows()), "indices in range");
  check_mesh(m, "[fuzz]");
  return 0;
}
