// Pipeline-private helpers shared by several sources (not installed).
#pragma once

#include <cstdint>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/types.h"

namespace ukmd::pipeline::detail {

// §2.5 comps(X): connected components of X (#X x 3) under threshold 0.2 x the largest half-extent
// of min_volume_box(X), by KD-tree radius queries and a union-find. (The engine's
// count_point_components is the intended home; this local copy keeps the pipeline working while
// that lands.)
int32_t count_point_components(const Points& X);

// Merges the meshes of `parts` (indices into `meshes`), in the given order, without copying the
// inputs first.
Mesh merge_selected(const std::vector<const Mesh*>& meshes, const std::vector<int32_t>& parts);

}  // namespace ukmd::pipeline::detail
