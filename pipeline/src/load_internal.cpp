#include "load_internal.h"

#include <numeric>

#include "ukmd/engine/box.h"
#include "ukmd/engine/kdtree.h"

namespace ukmd::pipeline::detail {

int32_t count_point_components(const Points& X) {
  if (X.rows() == 0) return 0;
  const Box box = min_volume_box(X);
  const float threshold = 0.2f * box.z.maxCoeff();
  std::vector<int32_t> parent(static_cast<size_t>(X.rows()));
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int32_t a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  KdTree tree(X);
  std::vector<Neighbor> nb;
  int32_t count = static_cast<int32_t>(X.rows());
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    tree.radius(Vec3f(X.row(i).transpose()), threshold, nb, /*sorted=*/false);
    for (const Neighbor& n : nb) {
      const int32_t a = find(static_cast<int32_t>(i)), b = find(n.index);
      if (a != b) {
        parent[std::max(a, b)] = std::min(a, b);
        --count;
      }
    }
  }
  return count;
}

Mesh merge_selected(const std::vector<const Mesh*>& meshes, const std::vector<int32_t>& parts) {
  std::vector<const Mesh*> sel;
  sel.reserve(parts.size());
  for (int32_t p : parts) sel.push_back(meshes.at(static_cast<size_t>(p)));
  return merge_meshes(std::span<const Mesh* const>(sel));
}

}  // namespace ukmd::pipeline::detail
