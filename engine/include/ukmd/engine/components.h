// Connected components of a point cloud under a distance threshold (pipeline/METHOD.md §2.5): points
// closer than `threshold` are joined, and components are the transitive closure. Built from
// KD-tree radius queries plus a union-find, O(#X log #X + edges) instead of the reference's
// O(n^2) distance matrix. Labels are deterministic: component k is the one whose smallest point
// index is the k-th smallest, so point 0 always has label 0.
#pragma once

#include <cstdint>
#include <vector>

#include "ukmd/engine/types.h"

namespace ukmd {

struct Components {
  std::vector<int32_t> label;  // #X labels in [0, count)
  int32_t count = 0;
};

// `X` #X x 3 points, any frame; an edge joins i and j when |X_i - X_j| < threshold (strict).
Components point_components(const Points& X, float threshold);

// §2.5 comps(X): number of components with threshold 0.2 x the largest half-extent of
// min_volume_box(X). `X` #X x 3, #X >= 1.
int32_t count_point_components(const Points& X);

}  // namespace ukmd
