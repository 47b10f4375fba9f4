#include "ukmd/engine/mesh_repair.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <set>
#include <unordered_map>
#include <unordered_set>

#include <Eigen/Geometry>

#include "union_find.h"

namespace ukmd {
namespace {

using Tri = std::array<int32_t, 3>;

uint64_t edge_key(int32_t a, int32_t b) {
  return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32) | static_cast<uint32_t>(b);
}

struct CellHash {
  size_t operator()(const std::array<int64_t, 3>& c) const {
    return static_cast<size_t>(c[0] * 73856093LL ^ c[1] * 19349663LL ^ c[2] * 83492791LL);
  }
};

// Vertex i -> index of the first vertex in its grid cell (in order of first appearance).
std::vector<int32_t> weld(const Points& V, double tol, std::vector<Vec3d>& out, int32_t& welded) {
  std::unordered_map<std::array<int64_t, 3>, int32_t, CellHash> cell;
  std::vector<int32_t> map(static_cast<size_t>(V.rows()));
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    const Vec3d p = V.row(i).cast<double>().transpose();
    const std::array<int64_t, 3> c = {std::llround(p.x() / tol), std::llround(p.y() / tol), std::llround(p.z() / tol)};
    auto [it, fresh] = cell.try_emplace(c, static_cast<int32_t>(out.size()));
    if (fresh) out.push_back(p);
    else ++welded;
    map[static_cast<size_t>(i)] = it->second;
  }
  return map;
}

double tri_area(const std::vector<Vec3d>& V, const Tri& t) {
  return 0.5 * (V[static_cast<size_t>(t[1])] - V[static_cast<size_t>(t[0])])
                   .cross(V[static_cast<size_t>(t[2])] - V[static_cast<size_t>(t[0])])
                   .norm();
}

// Faces with three distinct corners, non-zero area, and corners not seen before.
std::vector<Tri> clean_faces(const Faces& F, const std::vector<int32_t>& map, const std::vector<Vec3d>& V,
                             double min_area, RepairStats& st) {
  std::vector<Tri> out;
  std::set<Tri> seen;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    Tri t = {map[static_cast<size_t>(F(f, 0))], map[static_cast<size_t>(F(f, 1))], map[static_cast<size_t>(F(f, 2))]};
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || !(tri_area(V, t) > min_area)) {
      ++st.degenerate;
      continue;
    }
    Tri s = t;
    std::sort(s.begin(), s.end());
    if (!seen.insert(s).second) {
      ++st.duplicate;
      continue;
    }
    out.push_back(t);
  }
  return out;
}

bool has_directed(const Tri& t, int32_t a, int32_t b) {
  for (int k = 0; k < 3; ++k)
    if (t[static_cast<size_t>(k)] == a && t[static_cast<size_t>((k + 1) % 3)] == b) return true;
  return false;
}

// Breadth-first orientation over manifold edges; returns each face's patch label.
std::vector<int32_t> orient_patches(std::vector<Tri>& T, std::vector<char>& flip) {
  std::unordered_map<uint64_t, std::vector<int32_t>> by_edge;  // undirected edge -> faces
  for (size_t f = 0; f < T.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int32_t a = T[f][static_cast<size_t>(k)], b = T[f][static_cast<size_t>((k + 1) % 3)];
      by_edge[edge_key(std::min(a, b), std::max(a, b))].push_back(static_cast<int32_t>(f));
    }
  std::vector<int32_t> patch(T.size(), -1);
  int32_t next = 0;
  for (size_t seed = 0; seed < T.size(); ++seed) {
    if (patch[seed] >= 0) continue;
    std::deque<int32_t> queue = {static_cast<int32_t>(seed)};
    patch[seed] = next;
    while (!queue.empty()) {
      const auto f = static_cast<size_t>(queue.front());
      queue.pop_front();
      for (int k = 0; k < 3; ++k) {
        const int32_t a = T[f][static_cast<size_t>(k)], b = T[f][static_cast<size_t>((k + 1) % 3)];
        const std::vector<int32_t>& fs = by_edge[edge_key(std::min(a, b), std::max(a, b))];
        if (fs.size() != 2) continue;  // boundary or non-manifold: not a path for orientation
        const auto g = static_cast<size_t>(fs[0] == static_cast<int32_t>(f) ? fs[1] : fs[0]);
        if (patch[g] >= 0) continue;
        if (has_directed(T[g], a, b)) {  // same direction as f: reverse g
          std::swap(T[g][1], T[g][2]);
          flip[g] ^= 1;
        }
        patch[g] = next;
        queue.push_back(static_cast<int32_t>(g));
      }
    }
    ++next;
  }
  return patch;
}

// Reverses every patch whose signed volume about its own centroid is negative.
void orient_outward(std::vector<Tri>& T, const std::vector<Vec3d>& V, const std::vector<int32_t>& patch,
                    std::vector<char>& flip) {
  const int32_t n = patch.empty() ? 0 : *std::max_element(patch.begin(), patch.end()) + 1;
  std::vector<Vec3d> centre(static_cast<size_t>(n), Vec3d::Zero());
  std::vector<double> count(static_cast<size_t>(n), 0.0), volume(static_cast<size_t>(n), 0.0);
  for (size_t f = 0; f < T.size(); ++f)
    for (int32_t v : T[f]) {
      centre[static_cast<size_t>(patch[f])] += V[static_cast<size_t>(v)];
      count[static_cast<size_t>(patch[f])] += 1;
    }
  for (size_t f = 0; f < T.size(); ++f) {
    const Vec3d& c = centre[static_cast<size_t>(patch[f])] / count[static_cast<size_t>(patch[f])];
    const Vec3d a = V[static_cast<size_t>(T[f][0])] - c, b = V[static_cast<size_t>(T[f][1])] - c,
                d = V[static_cast<size_t>(T[f][2])] - c;
    volume[static_cast<size_t>(patch[f])] += a.dot(b.cross(d));
  }
  for (size_t f = 0; f < T.size(); ++f)
    if (volume[static_cast<size_t>(patch[f])] < 0) {
      std::swap(T[f][1], T[f][2]);
      flip[f] ^= 1;
    }
}

// No directed edge twice: flip a face that repeats one, or give it its own corners.
void separate_conflicts(std::vector<Tri>& T, std::vector<Vec3d>& V, std::vector<char>& flip, RepairStats& st) {
  std::unordered_set<uint64_t> used;
  auto clean = [&](const Tri& t) {
    for (int k = 0; k < 3; ++k)
      if (used.contains(edge_key(t[static_cast<size_t>(k)], t[static_cast<size_t>((k + 1) % 3)]))) return false;
    return true;
  };
  for (size_t f = 0; f < T.size(); ++f) {
    Tri& t = T[f];
    if (!clean(t)) {
      const Tri r = {t[0], t[2], t[1]};
      if (clean(r)) {
        t = r;
        flip[f] ^= 1;
      } else {
        for (int32_t& v : t) {
          V.push_back(V[static_cast<size_t>(v)]);
          v = static_cast<int32_t>(V.size() - 1);
        }
        ++st.split;
      }
    }
    for (int k = 0; k < 3; ++k) used.insert(edge_key(t[static_cast<size_t>(k)], t[static_cast<size_t>((k + 1) % 3)]));
  }
}

// Only the vertices the faces use, renumbered in order of first use.
Mesh compact(const std::vector<Tri>& T, const std::vector<Vec3d>& V) {
  std::vector<int32_t> id(V.size(), -1);
  Mesh m;
  m.F.resize(static_cast<Eigen::Index>(T.size()), 3);
  std::vector<Vec3d> used;
  for (size_t f = 0; f < T.size(); ++f)
    for (int k = 0; k < 3; ++k) {
      int32_t& slot = id[static_cast<size_t>(T[f][static_cast<size_t>(k)])];
      if (slot < 0) {
        slot = static_cast<int32_t>(used.size());
        used.push_back(V[static_cast<size_t>(T[f][static_cast<size_t>(k)])]);
      }
      m.F(static_cast<Eigen::Index>(f), k) = slot;
    }
  m.V.resize(static_cast<Eigen::Index>(used.size()), 3);
  for (size_t i = 0; i < used.size(); ++i) m.V.row(static_cast<Eigen::Index>(i)) = used[i].cast<float>().transpose();
  return m;
}

}  // namespace

Mesh repair_mesh(const Mesh& mesh, double weld_tol, RepairStats* stats) {
  check_mesh(mesh, "[repair_mesh]");
  RepairStats st;
  if (mesh.F.rows() == 0 || mesh.V.rows() == 0) {
    if (stats) *stats = st;
    return {};
  }
  const Aabb box = bounding_box(mesh);
  const double diag = (box.hi - box.lo).cast<double>().norm();
  const double tol = weld_tol >= 0 ? std::max(weld_tol, 1e-30) : std::max(1e-6 * diag, 1e-30);
  std::vector<Vec3d> V;
  const std::vector<int32_t> map = weld(mesh.V, tol, V, st.welded);
  std::vector<Tri> T = clean_faces(mesh.F, map, V, 0.0, st);
  std::vector<char> flip(T.size(), 0);
  const std::vector<int32_t> patch = orient_patches(T, flip);
  orient_outward(T, V, patch, flip);
  separate_conflicts(T, V, flip, st);
  st.flipped = static_cast<int32_t>(std::count(flip.begin(), flip.end(), 1));
  if (stats) *stats = st;
  return compact(T, V);
}

Components face_components(const Mesh& mesh) {
  check_mesh(mesh, "[face_components]");
  detail::UnionFind uf(static_cast<int32_t>(mesh.V.rows()));
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    uf.unite(mesh.F(f, 0), mesh.F(f, 1));
    uf.unite(mesh.F(f, 0), mesh.F(f, 2));
  }
  Components out;
  out.label.assign(static_cast<size_t>(mesh.F.rows()), -1);
  std::unordered_map<int32_t, int32_t> label_of_root;
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    auto [it, fresh] = label_of_root.try_emplace(uf.find(mesh.F(f, 0)), out.count);
    if (fresh) ++out.count;
    out.label[static_cast<size_t>(f)] = it->second;
  }
  return out;
}

}  // namespace ukmd
