// Exact mesh-to-mesh surface distance for the SSTK-style pre graph (part_graph.h): a small AABB
// tree over b's triangles with an early exit below the contact threshold, over the engine's
// exact triangle-triangle distance (triangle_distance.h).
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include <Eigen/Geometry>

#include "ukmd/engine/triangle_distance.h"
#include "ukmd/pipeline/load/part_graph.h"

namespace ukmd::pipeline {
namespace {

using V3 = Eigen::Vector3d;

struct Node {
  Eigen::AlignedBox3d box;
  int32_t left = -1, right = -1, begin = 0, end = 0;  // children, or a leaf range of `order`
};

struct TriTree {
  std::vector<std::array<V3, 3>> tris;
  std::vector<Eigen::AlignedBox3d> boxes;
  std::vector<int32_t> order;
  std::vector<Node> nodes;

  explicit TriTree(const Mesh& m) {
    const Eigen::Index nf = m.F.rows();
    tris.resize(static_cast<size_t>(nf));
    boxes.resize(static_cast<size_t>(nf));
    for (Eigen::Index f = 0; f < nf; ++f) {
      Eigen::AlignedBox3d bx;
      for (int k = 0; k < 3; ++k) {
        tris[f][k] = m.V.row(m.F(f, k)).transpose().cast<double>();
        bx.extend(tris[f][k]);
      }
      boxes[f] = bx;
    }
    order.resize(static_cast<size_t>(nf));
    std::iota(order.begin(), order.end(), 0);
    if (nf > 0) build(0, static_cast<int32_t>(nf));
  }

  int32_t build(int32_t begin, int32_t end) {
    Node node;
    for (int32_t k = begin; k < end; ++k) node.box.extend(boxes[order[k]]);
    node.begin = begin;
    node.end = end;
    const int32_t id = static_cast<int32_t>(nodes.size());
    nodes.push_back(node);
    if (end - begin > 8) {
      int axis;
      (node.box.max() - node.box.min()).maxCoeff(&axis);
      const int32_t mid = (begin + end) / 2;
      std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end,
                       [&](int32_t x, int32_t y) { return boxes[x].center()[axis] < boxes[y].center()[axis]; });
      const int32_t l = build(begin, mid), r = build(mid, end);
      nodes[id].left = l;
      nodes[id].right = r;
    }
    return id;
  }
};

double box_box_sq(const Eigen::AlignedBox3d& a, const Eigen::AlignedBox3d& b) {
  double s = 0;
  for (int k = 0; k < 3; ++k) {
    const double g = std::max({0.0, a.min()[k] - b.max()[k], b.min()[k] - a.max()[k]});
    s += g * g;
  }
  return s;
}

}  // namespace

double mesh_min_distance(const Mesh& a, const Mesh& b, double stop_below, double max_dist) {
  const double inf = std::numeric_limits<double>::infinity();
  if (a.F.rows() == 0 || b.F.rows() == 0) return inf;
  Eigen::AlignedBox3d ba, bb;
  for (Eigen::Index i = 0; i < a.V.rows(); ++i) ba.extend(a.V.row(i).transpose().cast<double>());
  for (Eigen::Index i = 0; i < b.V.rows(); ++i) bb.extend(b.V.row(i).transpose().cast<double>());
  if (box_box_sq(ba, bb) > max_dist * max_dist) return inf;
  const TriTree tb(b);
  const TriTree ta(a);  // its per-triangle boxes prune the traversal
  double best = max_dist * max_dist;
  bool found = false;
  const double stop_sq = stop_below * stop_below;
  std::vector<int32_t> stack;
  for (size_t f = 0; f < ta.tris.size(); ++f) {
    const auto& box = ta.boxes[f];
    if (box_box_sq(box, tb.nodes[0].box) >= best) continue;
    stack.assign(1, 0);
    while (!stack.empty()) {
      const Node& nd = tb.nodes[stack.back()];
      stack.pop_back();
      if (box_box_sq(box, nd.box) >= best) continue;
      if (nd.left < 0) {
        for (int32_t k = nd.begin; k < nd.end; ++k) {
          const int32_t g = tb.order[k];
          if (box_box_sq(box, tb.boxes[g]) >= best) continue;
          const double d = triangle_triangle_sq_dist(ta.tris[f], tb.tris[g]);
          if (d < best) {
            best = d;
            found = true;
          }
          if (best < stop_sq || best == 0.0) return std::sqrt(best);
        }
      } else {
        stack.push_back(nd.left);
        stack.push_back(nd.right);
      }
    }
  }
  // Not `found` means no pair came within max_dist.
  return found ? std::sqrt(best) : inf;
}

}  // namespace ukmd::pipeline
