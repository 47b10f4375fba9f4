// Pipeline-private helpers shared by several sources (not installed).
#pragma once

#include <cstdint>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/types.h"

namespace ukmd::pipeline::detail {

// Merges the meshes of `parts` (indices into `meshes`), in the given order, without copying the
// inputs first.
Mesh merge_selected(const std::vector<const Mesh*>& meshes, const std::vector<int32_t>& parts);

}  // namespace ukmd::pipeline::detail
