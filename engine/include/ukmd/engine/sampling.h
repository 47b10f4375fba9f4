// Area-weighted random sampling of a mesh surface (trimesh.sample.sample_surface): a triangle is
// chosen with probability proportional to its area, then a point uniform inside it via the
// square-root trick p = (1 - sqrt(r1)) a + sqrt(r1) (1 - r2) b + sqrt(r1) r2 c. Every part cloud
// of UKMD (1024 points per part, 4096 for the base pool and the part graph) is drawn this way.
// Deterministic: the result depends only on the mesh and the state of the Rng passed in (the
// samples are drawn serially in a fixed order; no thread count dependence).
#pragma once

#include <cstdint>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/rng.h"
#include "ukmd/engine/types.h"

namespace ukmd {

// n x 3 points on the surface of `mesh` (n >= 0). Degenerate triangles are never chosen.
// When `face` is not null it receives the n source triangle indices.
// Throws std::invalid_argument ("[sampling] ... zero total surface area") for a mesh whose
// total area is 0 (no faces, or only degenerate ones) when n > 0, and for a bad index in F.
Points sample_surface(const Mesh& mesh, int64_t n, Rng& rng, std::vector<int32_t>* face = nullptr);

// n rows drawn uniformly with replacement from `X` (#X x 3, #X > 0 when n > 0); used to
// resample the in-box base points back to a fixed count (pipeline/METHOD.md §2 step 3).
Points resample_with_replacement(const Points& X, int64_t n, Rng& rng);

}  // namespace ukmd
