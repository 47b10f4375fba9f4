#include "load_internal.h"

namespace ukmd::pipeline::detail {

Mesh merge_selected(const std::vector<const Mesh*>& meshes, const std::vector<int32_t>& parts) {
  std::vector<const Mesh*> sel;
  sel.reserve(parts.size());
  for (int32_t p : parts) sel.push_back(meshes.at(static_cast<size_t>(p)));
  return merge_meshes(std::span<const Mesh* const>(sel));
}

}  // namespace ukmd::pipeline::detail
