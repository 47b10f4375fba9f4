#include "ukmd/engine/convex_hull.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

#include <Eigen/Geometry>

namespace ukmd {
namespace {

struct Face {
  std::array<int32_t, 3> v;      // counter-clockwise from outside
  std::array<int32_t, 3> nb;     // nb[i]: face across edge (v[i], v[i+1])
  Vec3d n;                       // unit outward normal
  double d;                      // plane: n.x = d
  std::vector<int32_t> outside;  // points more than eps outside this face
  int32_t far = -1;              // the farthest of them
  double far_dist = 0;
  bool alive = true;
  int32_t visit = -1;  // horizon pass that last marked the face visible
};

class QuickHull {
 public:
  QuickHull(const PointsD& X, double eps) : X_(X), eps_(eps) {}

  bool run() {
    if (!initial_simplex()) return false;
    std::vector<int32_t> todo;
    for (;;) {
      // Deterministic choice: the lowest-index live face with outside points.
      while (next_ < static_cast<int32_t>(faces_.size()) && (!faces_[next_].alive || faces_[next_].outside.empty()))
        ++next_;
      if (next_ == static_cast<int32_t>(faces_.size())) break;
      add_point(next_);
    }
    return true;
  }

  Hull3 result() const {
    Hull3 h;
    std::vector<char> used(static_cast<size_t>(X_.rows()), 0);
    for (const Face& f : faces_) {
      if (!f.alive) continue;
      h.faces.emplace_back(f.v[0], f.v[1], f.v[2]);
      for (int32_t v : f.v) used[static_cast<size_t>(v)] = 1;
    }
    for (size_t i = 0; i < used.size(); ++i)
      if (used[i]) h.vertices.push_back(static_cast<int32_t>(i));
    return h;
  }

 private:
  Vec3d P(int32_t i) const { return X_.row(i).transpose(); }

  double dist(const Face& f, int32_t i) const { return f.n.dot(P(i)) - f.d; }

  int32_t make_face(int32_t a, int32_t b, int32_t c) {
    Face f;
    f.v = {a, b, c};
    f.nb = {-1, -1, -1};
    const Vec3d n = (P(b) - P(a)).cross(P(c) - P(a));
    const double len = n.norm();
    f.n = len > 0 ? Vec3d(n / len) : Vec3d::Zero();
    f.d = f.n.dot(P(a));
    faces_.push_back(std::move(f));
    return static_cast<int32_t>(faces_.size() - 1);
  }

  // Edge index j of face g with g.v[j] == a, g.v[j+1] == b.
  static int edge_of(const Face& g, int32_t a, int32_t b) {
    for (int j = 0; j < 3; ++j)
      if (g.v[j] == a && g.v[(j + 1) % 3] == b) return j;
    return -1;
  }

  void assign(const std::vector<int32_t>& pts, const std::vector<int32_t>& cands) {
    for (int32_t i : pts) {
      // The face the point is farthest outside of (better-shaped hulls than first-fit).
      int32_t best = -1;
      double best_d = eps_;
      for (int32_t fi : cands) {
        const double dd = dist(faces_[fi], i);
        if (dd > best_d) {
          best_d = dd;
          best = fi;
        }
      }
      if (best < 0) continue;  // inside (within eps)
      Face& f = faces_[best];
      f.outside.push_back(i);
      if (best_d > f.far_dist) {
        f.far_dist = best_d;
        f.far = i;
      }
    }
  }

  bool initial_simplex() {
    const int32_t n = static_cast<int32_t>(X_.rows());
    if (n < 4) return false;
    // Two most distant of the six axis extremes.
    std::array<int32_t, 6> ext{};
    for (int d = 0; d < 3; ++d) {
      Eigen::Index lo, hi;
      X_.col(d).minCoeff(&lo);
      X_.col(d).maxCoeff(&hi);
      ext[2 * d] = static_cast<int32_t>(lo);
      ext[2 * d + 1] = static_cast<int32_t>(hi);
    }
    int32_t i0 = ext[0], i1 = ext[1];
    double best = -1;
    for (int a = 0; a < 6; ++a)
      for (int b = a + 1; b < 6; ++b) {
        const double dd = (P(ext[a]) - P(ext[b])).squaredNorm();
        if (dd > best) {
          best = dd;
          i0 = ext[a];
          i1 = ext[b];
        }
      }
    if (std::sqrt(best) <= eps_) return false;
    // Farthest from the line i0-i1.
    const Vec3d p0 = P(i0), u = (P(i1) - p0).normalized();
    int32_t i2 = -1;
    best = eps_;
    for (int32_t i = 0; i < n; ++i) {
      const double dd = (P(i) - p0).cross(u).norm();
      if (dd > best) {
        best = dd;
        i2 = i;
      }
    }
    if (i2 < 0) return false;  // collinear
    // Farthest from the plane.
    const Vec3d nrm = (P(i1) - p0).cross(P(i2) - p0).normalized();
    int32_t i3 = -1;
    best = eps_;
    for (int32_t i = 0; i < n; ++i) {
      const double dd = std::abs(nrm.dot(P(i) - p0));
      if (dd > best) {
        best = dd;
        i3 = i;
      }
    }
    if (i3 < 0) return false;  // flat
    // Orient so i3 is below face (i0, i1, i2), i.e. the face looks outward.
    if (nrm.dot(P(i3) - p0) > 0) std::swap(i1, i2);
    interior_ = (P(i0) + P(i1) + P(i2) + P(i3)) / 4;  // strictly inside every later hull
    const int32_t f0 = make_face(i0, i1, i2);
    const int32_t f1 = make_face(i0, i3, i1);
    const int32_t f2 = make_face(i1, i3, i2);
    const int32_t f3 = make_face(i2, i3, i0);
    const std::array<int32_t, 4> fs{f0, f1, f2, f3};
    // Link neighbours by matching reversed edges.
    for (int32_t a : fs)
      for (int e = 0; e < 3; ++e) {
        Face& fa = faces_[a];
        for (int32_t b : fs) {
          if (b == a) continue;
          const int j = edge_of(faces_[b], fa.v[(e + 1) % 3], fa.v[e]);
          if (j >= 0) fa.nb[e] = b;
        }
      }
    std::vector<int32_t> pts;
    pts.reserve(static_cast<size_t>(n));
    for (int32_t i = 0; i < n; ++i)
      if (i != i0 && i != i1 && i != i2 && i != i3) pts.push_back(i);
    assign(pts, std::vector<int32_t>(fs.begin(), fs.end()));
    return true;
  }

  struct HorizonEdge {
    int32_t a, b;     // edge as seen from the visible side
    int32_t outside;  // the non-visible face across it
    int32_t inside;   // the visible face it bounds
  };

  // Floods the faces visible from pe (more than eps in front, or in forced_) from fi and
  // collects the horizon edges around them.
  void flood(int32_t fi, const Vec3d& pe) {
    ++pass_;
    visible_.clear();
    horizon_.clear();
    stack_.clear();
    faces_[fi].visit = pass_;
    stack_.push_back(fi);
    while (!stack_.empty()) {
      const int32_t f = stack_.back();
      stack_.pop_back();
      visible_.push_back(f);
      for (int e = 0; e < 3; ++e) {
        const int32_t g = faces_[f].nb[e];
        if (faces_[g].visit == pass_) continue;
        const bool forced = std::find(forced_.begin(), forced_.end(), g) != forced_.end();
        if (forced || faces_[g].n.dot(pe) - faces_[g].d > eps_) {
          faces_[g].visit = pass_;
          stack_.push_back(g);
        } else {
          horizon_.push_back({faces_[f].v[e], faces_[f].v[(e + 1) % 3], g, f});
        }
      }
    }
  }

  // A face across the horizon that the cone would fold over, or -1. An eye barely above a
  // near-flat region can lie beyond a horizon edge (over a neighbour it is within eps of):
  // the cone face on that edge then faces the hull's interior and swallows it. That
  // neighbour must be replaced too.
  int32_t folded_neighbour(const Vec3d& pe) const {
    for (const HorizonEdge& h : horizon_) {
      const Vec3d n = (P(h.b) - P(h.a)).cross(pe - P(h.a));
      if (n.dot(interior_ - P(h.a)) >= 0) return h.outside;
    }
    return -1;
  }

  void add_point(int32_t fi) {
    const int32_t eye = faces_[fi].far;
    const Vec3d pe = P(eye);
    // Flood the visible region from fi (iterative DFS); collect horizon edges. Grow it over
    // near-coplanar neighbours the cone would fold over; one that is clearly behind the eye
    // means the eye is within rounding noise of the hull (handled below as inside).
    forced_.clear();
    bool ok = true;
    for (;;) {
      flood(fi, pe);
      const int32_t g = folded_neighbour(pe);
      if (g < 0) break;
      if (faces_[g].n.dot(pe) - faces_[g].d < -eps_ || forced_.size() >= faces_.size()) {
        ok = false;
        break;
      }
      forced_.push_back(g);
    }
    // Chain into one loop: a_{k+1} == b_k. Anything else (two loops, a pinched vertex) means
    // the eye is within rounding noise of the hull: treat it as inside.
    const size_t m = horizon_.size();
    ok = ok && m >= 3;
    if (ok) {
      chain_.assign(1, 0);
      std::vector<char> used(m, 0);
      used[0] = 1;
      for (size_t k = 1; k < m && ok; ++k) {
        const int32_t want = horizon_[chain_.back()].b;
        size_t found = m;
        for (size_t j = 0; j < m; ++j)
          if (!used[j] && horizon_[j].a == want) {
            if (found != m) ok = false;  // two edges leave one vertex
            found = j;
          }
        if (found == m) ok = false;
        if (!ok) break;
        used[found] = 1;
        chain_.push_back(found);
      }
      if (ok && horizon_[chain_.back()].b != horizon_[0].a) ok = false;
    }
    if (!ok) {
      for (int32_t f : visible_) faces_[f].visit = -1;
      Face& f = faces_[fi];
      f.outside.erase(std::find(f.outside.begin(), f.outside.end(), eye));
      recompute_far(f);
      return;
    }
    // Cone of new faces (a, b, eye) over the horizon, in loop order.
    const int32_t first_new = static_cast<int32_t>(faces_.size());
    for (size_t k = 0; k < m; ++k) {
      const HorizonEdge h = horizon_[chain_[k]];
      const int32_t nf = make_face(h.a, h.b, eye);
      Face& g = faces_[h.outside];
      g.nb[edge_of(g, h.b, h.a)] = nf;
      faces_[nf].nb[0] = h.outside;
    }
    for (size_t k = 0; k < m; ++k) {
      const int32_t nf = first_new + static_cast<int32_t>(k);
      faces_[nf].nb[1] = first_new + static_cast<int32_t>((k + 1) % m);      // edge (b, eye)
      faces_[nf].nb[2] = first_new + static_cast<int32_t>((k + m - 1) % m);  // edge (eye, a)
    }
    // Reassign the orphaned outside points to the cone.
    std::vector<int32_t> orphans;
    for (int32_t f : visible_) {
      Face& vf = faces_[f];
      vf.alive = false;
      for (int32_t i : vf.outside)
        if (i != eye) orphans.push_back(i);
      std::vector<int32_t>().swap(vf.outside);
    }
    std::sort(orphans.begin(), orphans.end());  // assignment order independent of flood order
    std::vector<int32_t> cone(m);
    std::iota(cone.begin(), cone.end(), first_new);
    assign(orphans, cone);  // only cone faces gain points, so next_ need not move back
  }

  void recompute_far(Face& f) const {
    f.far = -1;
    f.far_dist = 0;
    for (int32_t i : f.outside) {
      const double dd = dist(f, i);
      if (dd > f.far_dist) {
        f.far_dist = dd;
        f.far = i;
      }
    }
    if (f.far < 0) f.outside.clear();
  }

  const PointsD& X_;
  double eps_;
  std::vector<Face> faces_;
  int32_t next_ = 0;
  int32_t pass_ = 0;
  Vec3d interior_ = Vec3d::Zero();
  std::vector<int32_t> visible_, stack_, forced_;
  std::vector<HorizonEdge> horizon_;
  std::vector<size_t> chain_;
};

}  // namespace

Hull3 convex_hull_3d(const PointsD& X, double eps) {
  if (eps < 0) {
    // Plain loops: Eigen's vectorised reductions here trip a GCC 12 AVX-512 false warning.
    double amax = 0;
    Vec3d lo = Vec3d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
    for (Eigen::Index i = 0; i < X.rows(); ++i)
      for (int d = 0; d < 3; ++d) {
        amax = std::max(amax, std::abs(X(i, d)));
        lo[d] = std::min(lo[d], X(i, d));
        hi[d] = std::max(hi[d], X(i, d));
      }
    eps = X.rows() > 0 ? 1e-6 * (amax + (hi - lo).maxCoeff()) : 0.0;
  }
  if (!X.allFinite()) return {};
  QuickHull qh(X, eps);
  if (!qh.run()) return {};
  return qh.result();
}

std::vector<int32_t> convex_hull_2d(const Eigen::Matrix<double, Eigen::Dynamic, 2>& P) {
  const int32_t n = static_cast<int32_t>(P.rows());
  std::vector<int32_t> idx(static_cast<size_t>(n));
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](int32_t a, int32_t b) {
    if (P(a, 0) != P(b, 0)) return P(a, 0) < P(b, 0);
    if (P(a, 1) != P(b, 1)) return P(a, 1) < P(b, 1);
    return a < b;
  });
  auto cross = [&](int32_t o, int32_t a, int32_t b) {
    return (P(a, 0) - P(o, 0)) * (P(b, 1) - P(o, 1)) - (P(a, 1) - P(o, 1)) * (P(b, 0) - P(o, 0));
  };
  std::vector<int32_t> h(2 * static_cast<size_t>(n) + 1);
  size_t k = 0;
  for (int32_t i : idx) {  // lower chain
    while (k >= 2 && cross(h[k - 2], h[k - 1], i) <= 0) --k;
    h[k++] = i;
  }
  for (size_t j = idx.size(), t = k + 1; j-- > 1;) {  // upper chain
    const int32_t i = idx[j - 1];
    while (k >= t && cross(h[k - 2], h[k - 1], i) <= 0) --k;
    h[k++] = i;
  }
  if (k > 1) --k;  // the last point repeats the first
  h.resize(k);
  // Duplicates of the start point can survive when all points coincide.
  if (h.size() == 2 && P(h[0], 0) == P(h[1], 0) && P(h[0], 1) == P(h[1], 1)) h.resize(1);
  return h;
}

}  // namespace ukmd
