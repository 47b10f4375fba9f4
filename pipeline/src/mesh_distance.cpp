// Exact mesh-to-mesh surface distance for the SSTK-style pre graph (part_graph.h). Kept local to
// the pipeline: a small AABB tree over b's triangles, and triangle-triangle distance as the
// minimum of 6 point-triangle and 9 segment-segment distances, or 0 when an edge of one
// triangle crosses the other (Ericson, Real-Time Collision Detection, 5.1.5 and 5.1.9).
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include <Eigen/Geometry>

#include "ukmd/pipeline/part_graph.h"

namespace ukmd::pipeline {
namespace {

using V3 = Eigen::Vector3d;

V3 closest_on_triangle(const V3& p, const V3& a, const V3& b, const V3& c) {
  const V3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const V3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const V3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const double den = va + vb + vc;
  if (!(std::abs(den) > 0)) return a;  // degenerate triangle: its edges are covered separately
  const double v = vb / den, w = vc / den;
  return a + ab * v + ac * w;
}

double seg_seg_sq(const V3& p1, const V3& q1, const V3& p2, const V3& q2) {
  const V3 d1 = q1 - p1, d2 = q2 - p2, r = p1 - p2;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double eps = 1e-300;
  double s, t;
  if (a <= eps && e <= eps) return r.squaredNorm();
  if (a <= eps) {
    s = 0;
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= eps) {
      t = 0;
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), den = a * e - b * b;
      s = den > 0 ? std::clamp((b * f - c * e) / den, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return ((p1 + d1 * s) - (p2 + d2 * t)).squaredNorm();
}

// Does segment pq cross triangle abc (including touching)?
bool seg_hits_triangle(const V3& p, const V3& q, const V3& a, const V3& b, const V3& c) {
  const V3 n = (b - a).cross(c - a);
  const double dp = n.dot(p - a), dq = n.dot(q - a);
  if ((dp > 0 && dq > 0) || (dp < 0 && dq < 0) || dp == dq) return false;  // same side or coplanar
  const V3 x = p + (q - p) * (dp / (dp - dq));
  const double s0 = (b - a).cross(x - a).dot(n), s1 = (c - b).cross(x - b).dot(n),
               s2 = (a - c).cross(x - c).dot(n);
  return (s0 >= 0 && s1 >= 0 && s2 >= 0) || (s0 <= 0 && s1 <= 0 && s2 <= 0);
}

double tri_tri_sq(const std::array<V3, 3>& t, const std::array<V3, 3>& u) {
  for (int k = 0; k < 3; ++k) {
    if (seg_hits_triangle(t[k], t[(k + 1) % 3], u[0], u[1], u[2])) return 0.0;
    if (seg_hits_triangle(u[k], u[(k + 1) % 3], t[0], t[1], t[2])) return 0.0;
  }
  double best = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    best = std::min(best, (t[k] - closest_on_triangle(t[k], u[0], u[1], u[2])).squaredNorm());
    best = std::min(best, (u[k] - closest_on_triangle(u[k], t[0], t[1], t[2])).squaredNorm());
    for (int l = 0; l < 3; ++l)
      best = std::min(best, seg_seg_sq(t[k], t[(k + 1) % 3], u[l], u[(l + 1) % 3]));
  }
  return best;
}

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
      std::nth_element(order.begin() + begin, order.begin() + mid, order.begin() + end, [&](int32_t x, int32_t y) {
        return boxes[x].center()[axis] < boxes[y].center()[axis];
      });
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
          const double d = tri_tri_sq(ta.tris[f], tb.tris[g]);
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
