#include "ukmd/pipeline/load/part_graph.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <numeric>

#include "ukmd/engine/check.h"
#include "ukmd/engine/kdtree.h"
#include "ukmd/engine/parallel.h"
#include "ukmd/engine/sampling.h"

namespace ukmd::pipeline {

void PartGraph::add_edge(int32_t a, int32_t b) {
  UKMD_CHECK(a != b && a >= 0 && b >= 0 && a < size() && b < size(),
             "[pipeline] bad edge (" << a << ", " << b << ") in a graph of " << size());
  auto insert = [](std::vector<int32_t>& v, int32_t x) {
    auto it = std::lower_bound(v.begin(), v.end(), x);
    if (it == v.end() || *it != x) v.insert(it, x);
  };
  insert(adj[static_cast<size_t>(a)], b);
  insert(adj[static_cast<size_t>(b)], a);
}

bool PartGraph::has_edge(int32_t a, int32_t b) const {
  const auto& v = adj.at(static_cast<size_t>(a));
  return std::binary_search(v.begin(), v.end(), b);
}

int64_t PartGraph::num_edges() const {
  int64_t n = 0;
  for (const auto& v : adj) n += static_cast<int64_t>(v.size());
  return n / 2;
}

bool PartGraph::has_isolated() const {
  if (adj.size() < 2) return false;
  return std::any_of(adj.begin(), adj.end(), [](const auto& v) { return v.empty(); });
}

namespace {

// Minimum Euclidean distance between two point clouds (KD-tree over b).
double cloud_min_distance(const Points& a, const Points& b) {
  if (a.rows() == 0 || b.rows() == 0) return std::numeric_limits<double>::infinity();
  KdTree tree(b);
  float best = std::numeric_limits<float>::infinity();
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    const Neighbor nb = tree.nearest(Vec3f(a.row(i).transpose()));
    best = std::min(best, nb.sq_dist);
  }
  return std::sqrt(static_cast<double>(best));
}

}  // namespace

PartGraph geometric_part_graph(std::span<const Mesh* const> meshes, int samples, double threshold, bool fresh_samples,
                               bool fallback_all, const Rng& rng, std::vector<double>* pair_dist) {
  const int32_t n = static_cast<int32_t>(meshes.size());
  PartGraph g(n);
  std::vector<double> d(static_cast<size_t>(n) * n, 0.0);
  std::vector<Points> clouds;
  if (!fresh_samples) {
    clouds.resize(static_cast<size_t>(n));
    parallel_for(0, n, [&](int64_t k) {
      Rng r = rng.split(static_cast<uint64_t>(k));
      clouds[static_cast<size_t>(k)] = sample_surface(*meshes[static_cast<size_t>(k)], samples, r);
    });
  }
  std::vector<std::pair<int32_t, int32_t>> pairs;
  for (int32_t i = 0; i < n; ++i)
    for (int32_t j = i + 1; j < n; ++j) pairs.emplace_back(i, j);
  parallel_for(0, static_cast<int64_t>(pairs.size()), [&](int64_t k) {
    const auto [i, j] = pairs[static_cast<size_t>(k)];
    double dist;
    if (fresh_samples) {
      Rng r = rng.split(static_cast<uint64_t>(i) * static_cast<uint64_t>(n) + static_cast<uint64_t>(j));
      const Points a = sample_surface(*meshes[static_cast<size_t>(i)], samples, r);
      const Points b = sample_surface(*meshes[static_cast<size_t>(j)], samples, r);
      dist = cloud_min_distance(a, b);
    } else {
      dist = cloud_min_distance(clouds[static_cast<size_t>(i)], clouds[static_cast<size_t>(j)]);
    }
    d[static_cast<size_t>(i) * n + j] = d[static_cast<size_t>(j) * n + i] = dist;
  });
  // The reference's loop: edges for close pairs j > i, then the fallback for an i still alone.
  std::vector<bool> has_edge(static_cast<size_t>(n), false);
  for (int32_t i = 0; i < n; ++i) {
    int32_t nearest = -1;
    double nearest_d = std::numeric_limits<double>::infinity();
    for (int32_t j = fallback_all ? 0 : i + 1; j < n; ++j) {
      if (j == i) continue;
      const double dij = d[static_cast<size_t>(i) * n + j];
      if (j > i && dij < threshold) {
        g.add_edge(i, j);
        has_edge[static_cast<size_t>(i)] = has_edge[static_cast<size_t>(j)] = true;
      }
      if (dij < nearest_d) {
        nearest_d = dij;
        nearest = j;
      }
    }
    if (!has_edge[static_cast<size_t>(i)] && nearest >= 0) {
      g.add_edge(i, nearest);
      has_edge[static_cast<size_t>(i)] = has_edge[static_cast<size_t>(nearest)] = true;
    }
  }
  if (pair_dist) *pair_dist = std::move(d);
  return g;
}

PartGraph pre_part_graph(std::span<const Mesh* const> meshes, std::span<const std::string> names, const LoadConfig& cfg,
                         const Rng& rng) {
  if (cfg.pre_graph == PreGraphMethod::kSstkMesh) return sstk_part_graph(meshes, names, cfg.sstk);
  const int32_t n = static_cast<int32_t>(meshes.size());
  std::vector<Points> clouds(static_cast<size_t>(n));
  parallel_for(0, n, [&](int64_t k) {
    Rng r = rng.split(static_cast<uint64_t>(k));
    clouds[static_cast<size_t>(k)] = sample_surface(*meshes[static_cast<size_t>(k)], cfg.pre_graph_samples, r);
  });
  std::vector<char> edge(static_cast<size_t>(n) * n, 0);
  parallel_for(0, static_cast<int64_t>(n) * n, [&](int64_t k) {
    const int64_t i = k / n, j = k % n;
    if (j <= i) return;
    edge[static_cast<size_t>(k)] =
        cloud_min_distance(clouds[static_cast<size_t>(i)], clouds[static_cast<size_t>(j)]) < cfg.pre_graph_threshold;
  });
  PartGraph g(n);
  for (int32_t i = 0; i < n; ++i)
    for (int32_t j = i + 1; j < n; ++j)
      if (edge[static_cast<size_t>(i) * n + j]) g.add_edge(i, j);
  return g;
}

PartGraph sstk_part_graph(std::span<const Mesh* const> meshes, std::span<const std::string> names,
                          const SstkParams& p) {
  const int32_t n = static_cast<int32_t>(meshes.size());
  UKMD_CHECK(names.size() == meshes.size(),
             "[pipeline] sstk_part_graph: " << names.size() << " names for " << meshes.size() << " meshes");
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> d(static_cast<size_t>(n) * n, inf);
  parallel_for(0, static_cast<int64_t>(n) * n, [&](int64_t k) {
    const int64_t i = k / n, j = k % n;
    if (j <= i) return;
    if (names[static_cast<size_t>(i)] == "unknown" || names[static_cast<size_t>(j)] == "unknown") return;
    double dij =
        mesh_min_distance(*meshes[static_cast<size_t>(i)], *meshes[static_cast<size_t>(j)], p.min_dist, p.max_dist);
    if (dij < p.min_dist) dij = 0.0;
    d[static_cast<size_t>(i) * n + j] = dij;
  });
  auto dist = [&](int32_t a, int32_t b) {
    return a < b ? d[static_cast<size_t>(a) * n + b] : d[static_cast<size_t>(b) * n + a];
  };
  PartGraph g(n);
  for (int32_t i = 0; i < n; ++i)
    for (int32_t j = i + 1; j < n; ++j)
      if (dist(i, j) < p.min_conn_dist) g.add_edge(i, j);
  // Components of the direct-contact graph.
  std::vector<int32_t> comp(static_cast<size_t>(n), -1);
  int32_t nc = 0;
  for (int32_t s = 0; s < n; ++s) {
    if (comp[static_cast<size_t>(s)] >= 0) continue;
    std::deque<int32_t> q{s};
    comp[static_cast<size_t>(s)] = nc;
    while (!q.empty()) {
      const int32_t u = q.front();
      q.pop_front();
      for (int32_t v : g.adj[static_cast<size_t>(u)])
        if (comp[static_cast<size_t>(v)] < 0) {
          comp[static_cast<size_t>(v)] = nc;
          q.push_back(v);
        }
    }
    ++nc;
  }
  std::vector<std::pair<int32_t, int32_t>> links;
  for (int32_t ca = 0; ca < nc; ++ca)
    for (int32_t cb = ca + 1; cb < nc; ++cb) {
      double dmin = inf;
      for (int32_t a = 0; a < n; ++a)
        for (int32_t b = 0; b < n; ++b)
          if (comp[static_cast<size_t>(a)] == ca && comp[static_cast<size_t>(b)] == cb)
            dmin = std::min(dmin, dist(a, b));
      if (!(dmin < p.max_conn_dist)) continue;
      for (int32_t a = 0; a < n; ++a)
        for (int32_t b = 0; b < n; ++b)
          if (comp[static_cast<size_t>(a)] == ca && comp[static_cast<size_t>(b)] == cb &&
              dist(a, b) < dmin + p.min_dist)
            links.emplace_back(a, b);
    }
  for (auto [a, b] : links) g.add_edge(a, b);
  return g;
}

std::vector<int32_t> articulation_points(const PartGraph& g) {
  const int32_t n = g.size();
  std::vector<int32_t> disc(static_cast<size_t>(n), -1), low(static_cast<size_t>(n), 0);
  std::vector<bool> cut(static_cast<size_t>(n), false);
  int32_t timer = 0;
  auto dfs = [&](auto&& self, int32_t u, int32_t parent) -> void {
    disc[static_cast<size_t>(u)] = low[static_cast<size_t>(u)] = timer++;
    int32_t children = 0;
    for (int32_t v : g.adj[static_cast<size_t>(u)]) {
      if (v == parent) continue;
      if (disc[static_cast<size_t>(v)] >= 0) {
        low[static_cast<size_t>(u)] = std::min(low[static_cast<size_t>(u)], disc[static_cast<size_t>(v)]);
        continue;
      }
      ++children;
      self(self, v, u);
      low[static_cast<size_t>(u)] = std::min(low[static_cast<size_t>(u)], low[static_cast<size_t>(v)]);
      if (parent >= 0 && low[static_cast<size_t>(v)] >= disc[static_cast<size_t>(u)])
        cut[static_cast<size_t>(u)] = true;
    }
    if (parent < 0 && children > 1) cut[static_cast<size_t>(u)] = true;
  };
  for (int32_t s = 0; s < n; ++s)
    if (disc[static_cast<size_t>(s)] < 0) dfs(dfs, s, -1);
  std::vector<int32_t> out;
  for (int32_t i = 0; i < n; ++i)
    if (cut[static_cast<size_t>(i)]) out.push_back(i);
  return out;
}

std::vector<int32_t> root_free_components(const PartGraph& g, int32_t p, const std::vector<bool>& is_root) {
  UKMD_CHECK(p >= 0 && p < g.size() && is_root.size() == static_cast<size_t>(g.size()),
             "[pipeline] root_free_components: bad part " << p << " or " << is_root.size() << " labels");
  std::vector<bool> visited(static_cast<size_t>(g.size()), false);
  visited[static_cast<size_t>(p)] = true;
  std::vector<int32_t> out;
  for (int32_t nb : g.adj[static_cast<size_t>(p)]) {
    if (visited[static_cast<size_t>(nb)]) continue;
    std::vector<int32_t> comp;
    std::deque<int32_t> q{nb};
    visited[static_cast<size_t>(nb)] = true;
    bool rooted = false;
    while (!q.empty()) {
      const int32_t u = q.front();
      q.pop_front();
      comp.push_back(u);
      rooted = rooted || is_root[static_cast<size_t>(u)];
      for (int32_t v : g.adj[static_cast<size_t>(u)])
        if (!visited[static_cast<size_t>(v)]) {
          visited[static_cast<size_t>(v)] = true;
          q.push_back(v);
        }
    }
    if (!rooted) out.insert(out.end(), comp.begin(), comp.end());
  }
  return out;
}

}  // namespace ukmd::pipeline
