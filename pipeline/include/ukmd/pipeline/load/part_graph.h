// Part graphs of one shape: which parts touch. Two are built (METHOD.md §1.2, §1.5, §1.7):
//   * the "pre" graph, standing in for the reference's precomputed SSTK connectivity, used only
//     to find the parts a moving part carries during pose variation (over all unfiltered parts);
//   * the geometric graph of §1.7 over the filtered parts, from which joints are built.
// Plus the graph algorithms both need: articulation (cut) vertices and the root-free components
// hanging off a vertex. Nodes are part indices 0..n-1; adjacency lists are kept sorted, which is
// the order the reference's networkx graphs yield for §1.7 edges (added in ascending (i, j)).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/rng.h"
#include "ukmd/pipeline/load/load_config.h"

namespace ukmd::pipeline {

struct PartGraph {
  std::vector<std::vector<int32_t>> adj;  // n lists, ascending, no self loops or duplicates

  PartGraph() = default;
  explicit PartGraph(int32_t n) : adj(static_cast<size_t>(n)) {}
  int32_t size() const { return static_cast<int32_t>(adj.size()); }
  void add_edge(int32_t a, int32_t b);  // idempotent; a != b
  bool has_edge(int32_t a, int32_t b) const;
  int64_t num_edges() const;
  bool has_isolated() const;  // some node without a neighbour (n >= 2)
};

// §1.7 geometric graph over `meshes` (n parts, shape frame). For i < j: the minimum point
// distance between `samples` surface samples of each part (fresh per pair when fresh_samples,
// as the reference does; else one cloud per part); edge when < threshold. Fallback: a part i
// with no edge after its own loop is joined to its nearest part among j > i (parity) or among
// all parts (fallback_all, G24). Pair p = (i, j) samples from rng.split(pair index), so the
// result does not depend on the thread count. `pair_dist` (optional) receives the n x n
// symmetric matrix of measured distances (row-major, 0 on the diagonal).
PartGraph geometric_part_graph(std::span<const Mesh* const> meshes, int samples, double threshold, bool fresh_samples,
                               bool fallback_all, const Rng& rng, std::vector<double>* pair_dist = nullptr);

// The pose-variation graph of `meshes` by `cfg.pre_graph`: kSampled joins parts whose sample
// clouds (cfg.pre_graph_samples each) come closer than cfg.pre_graph_threshold (no fallback);
// kSstkMesh applies sstk_part_graph. `names` are the mobility entry names (for SSTK's rule that
// parts named "unknown" get no edges).
PartGraph pre_part_graph(std::span<const Mesh* const> meshes, std::span<const std::string> names, const LoadConfig& cfg,
                         const Rng& rng);

// §1.2 SSTK ConnectivityGraphHelper rules on exact mesh distances d_ij (pairs whose AABBs are
// farther apart than max_dist are not measured; d < min_dist counts as 0): edge when
// d < min_conn_dist; then for every pair of connected components whose closest pair is within
// max_conn_dist, every cross pair with d < (component distance + min_dist) gets an edge.
PartGraph sstk_part_graph(std::span<const Mesh* const> meshes, std::span<const std::string> names,
                          const SstkParams& params);

// Exact minimum distance between the surfaces of `a` and `b` (triangle-triangle, an AABB tree
// over b). Returns early with a value < stop_below as soon as one is found, and +inf when the
// meshes' AABBs are farther apart than max_dist.
double mesh_min_distance(const Mesh& a, const Mesh& b, double stop_below = 0.0, double max_dist = 1e30);

// Articulation points (cut vertices) of the graph, ascending (networkx articulation_points).
std::vector<int32_t> articulation_points(const PartGraph& g);

// The reference's "floating" parts of p (§1.5 step 1, §2 step 1): remove p, BFS from each of its
// neighbours (ascending) and return, in discovery order, the parts of every component containing
// no root. `is_root` has one flag per node. Callers apply the "p is a non-root cut vertex" rule.
std::vector<int32_t> root_free_components(const PartGraph& g, int32_t p, const std::vector<bool>& is_root);

}  // namespace ukmd::pipeline
