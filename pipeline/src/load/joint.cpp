#include "ukmd/pipeline/load/joint.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "load_internal.h"
#include "ukmd/engine/box.h"
#include "ukmd/engine/components.h"
#include "ukmd/engine/check.h"
#include "ukmd/engine/sampling.h"

namespace ukmd::pipeline {

double contact_indices(const Points& M, const Points& B, int K, double step, std::vector<int32_t>& mov,
                       std::vector<int32_t>& base) {
  mov.clear();
  base.clear();
  const int64_t nm = M.rows(), nb = B.rows();
  K = static_cast<int>(std::min<int64_t>(K, nm * nb));
  if (K <= 0) return 0.0;
  UKMD_CHECK(step > 0, "[pipeline] contact step must be > 0");
  std::vector<double> sq(static_cast<size_t>(nm * nb));
  for (int64_t m = 0; m < nm; ++m) {
    const Eigen::RowVector3d x = M.row(m).cast<double>();
    for (int64_t b = 0; b < nb; ++b) sq[m * nb + b] = (B.row(b).cast<double>() - x).squaredNorm();
  }
  std::vector<double> tmp = sq;
  std::nth_element(tmp.begin(), tmp.begin() + (K - 1), tmp.end());
  const double kth = std::sqrt(tmp[K - 1]);
  // The reference grows tau by `step` from 0 until >= K distances are strictly below it, i.e.
  // until tau > (K-th smallest distance). Same accumulation, same rounding.
  double tau = 0.0;
  while (!(tau > kth)) tau += step;
  const double tau_sq = tau * tau;
  for (int64_t k = 0; k < nm * nb && static_cast<int>(mov.size()) < K; ++k)
    if (sq[k] < tau_sq) {
      mov.push_back(static_cast<int32_t>(k / nb));
      base.push_back(static_cast<int32_t>(k % nb));
    }
  return tau;
}

std::vector<Joint> build_joints(const std::vector<Part>& parts, const PartGraph& graph, const LoadConfig& cfg,
                                const Rng& rng) {
  const int32_t n = static_cast<int32_t>(parts.size());
  UKMD_CHECK(graph.size() == n, "[pipeline] build_joints: graph of " << graph.size() << " for " << n << " parts");
  std::vector<const Mesh*> meshes;
  std::vector<bool> is_root;
  for (const Part& p : parts) {
    UKMD_CHECK(p.mesh.F.rows() > 0, "[pipeline] build_joints needs part meshes (part " << p.id << ")");
    meshes.push_back(&p.mesh);
    is_root.push_back(p.is_root);
  }
  const std::vector<int32_t> cut = articulation_points(graph);
  const int P = cfg.part_points;
  const int K = static_cast<int>(P * cfg.contact_fraction);
  std::vector<Joint> joints(static_cast<size_t>(n));
  for (int32_t p = 0; p < n; ++p) {
    Joint& j = joints[p];
    j.part_id = p;
    j.gt = parts[p].gt;
    Rng r = rng.split(static_cast<uint64_t>(p));

    // 1. Moving group.
    j.mov_part_indices = {p};
    if (!is_root[p] && std::binary_search(cut.begin(), cut.end(), p)) {
      const auto extra = root_free_components(graph, p, is_root);
      j.mov_part_indices.insert(j.mov_part_indices.end(), extra.begin(), extra.end());
    }
    // 2. Base choice: neighbours by mesh area, descending (stable over ascending index).
    std::vector<int32_t> nbs = graph.adj[p];
    if (nbs.empty())
      throw ShapeSkipped(DropReason::kGraphIsolatedPart, "part " + std::to_string(p) + " has no neighbour");
    std::stable_sort(nbs.begin(), nbs.end(), [&](int32_t a, int32_t b) { return parts[a].area > parts[b].area; });
    if (static_cast<int>(nbs.size()) > cfg.base_neighbours) nbs.resize(static_cast<size_t>(cfg.base_neighbours));
    j.base_pool_parts = nbs;
    j.base_part_indices = {nbs[0]};

    // 3. Base cloud (sampled before the moving cloud, in the reference's order).
    const Points nb_pc = sample_surface(*meshes[nbs[0]], P, r);
    const Box nb_box = y_aligned_box(nb_pc);
    const Mesh pool_mesh = detail::merge_selected(meshes, nbs);
    const Points pool = sample_surface(pool_mesh, cfg.base_pool_samples, r);
    const std::vector<int32_t> inside = points_in_box(nb_box, pool, cfg.base_box_tolerance);

    // 4. Failure rules (whole shape).
    if (std::find(j.mov_part_indices.begin(), j.mov_part_indices.end(), nbs[0]) != j.mov_part_indices.end())
      throw ShapeSkipped(DropReason::kBaseInMovingGroup, "part " + std::to_string(p) + ": base part " +
                                                             std::to_string(nbs[0]) + " is in its moving group");
    if (inside.empty())
      throw ShapeSkipped(DropReason::kNoBasePoints, "part " + std::to_string(p) + ": no pool point inside base part " +
                                                        std::to_string(nbs[0]) + "'s box");
    Points kept(static_cast<Eigen::Index>(inside.size()), 3);
    for (size_t k = 0; k < inside.size(); ++k) kept.row(static_cast<Eigen::Index>(k)) = pool.row(inside[k]);
    j.base_pc = resample_with_replacement(kept, P, r);

    // 5.-7. Moving cloud, boxes, component counts.
    const Mesh mov_mesh = detail::merge_selected(meshes, j.mov_part_indices);
    j.mov_pc = sample_surface(mov_mesh, P, r);
    j.mov_box = min_volume_box(j.mov_pc);
    j.base_box = y_aligned_box(j.base_pc);
    j.mov_comp_count = count_point_components(j.mov_pc);
    j.base_comp_count = count_point_components(j.base_pc);

    // §2.6 contacts.
    if (cfg.compute_contacts)
      j.contact_threshold = contact_indices(j.mov_pc, j.base_pc, K, cfg.contact_step, j.contact_mov, j.contact_base);
  }
  return joints;
}

}  // namespace ukmd::pipeline
