#include "ukmd/engine/components.h"

#include <numeric>

#include "ukmd/engine/box.h"
#include "ukmd/engine/check.h"
#include "ukmd/engine/kdtree.h"
#include "ukmd/engine/parallel.h"
#include "union_find.h"

namespace ukmd {

Components point_components(const Points& X, float threshold) {
  UKMD_CHECK(threshold >= 0, "[components] negative threshold " << threshold);
  const auto n = static_cast<int32_t>(X.rows());
  Components out;
  out.label.assign(static_cast<size_t>(n), -1);
  if (n == 0) return out;
  const KdTree tree(X);
  // Radius queries in parallel into per-point lists (one writer each), unions serially.
  std::vector<std::vector<int32_t>> nbrs(static_cast<size_t>(n));
  parallel_for(
      0, n,
      [&](int64_t i) {
        std::vector<Neighbor> hits;
        tree.radius(X.row(i).transpose(), threshold, hits, /*sorted=*/false);
        auto& mine = nbrs[static_cast<size_t>(i)];
        for (const Neighbor& h : hits)
          if (h.index > i) mine.push_back(h.index);  // each edge once
      },
      256);
  detail::UnionFind uf(n);
  for (int32_t i = 0; i < n; ++i)
    for (int32_t j : nbrs[static_cast<size_t>(i)]) uf.unite(i, j);
  // Label by first appearance in index order.
  std::vector<int32_t> root_label(static_cast<size_t>(n), -1);
  for (int32_t i = 0; i < n; ++i) {
    int32_t& l = root_label[static_cast<size_t>(uf.find(i))];
    if (l < 0) l = out.count++;
    out.label[static_cast<size_t>(i)] = l;
  }
  return out;
}

int32_t count_point_components(const Points& X) {
  UKMD_CHECK(X.rows() >= 1, "[components] empty point set");
  const Box box = min_volume_box(X);
  return point_components(X, 0.2f * box.z.maxCoeff()).count;
}

}  // namespace ukmd
