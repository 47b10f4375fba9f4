#include "ukmd/autodiff/ops/rotation.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "axis_util.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::ad {
namespace {

using detail::for_rows;
using detail::leading;
using detail::row_broadcast;
using detail::RowBroadcast;
using detail::shape_error;
using detail::with_tail;

constexpr double kGuard = 1e-12;           // smallest divisor when normalising an axis or quaternion
constexpr int64_t kParallelMin = 1 << 15;  // work below which we stay serial

// v / max(|v|, guard) for a k-vector; returns the divisor.
template <class T, int K>
T unit(const T* v, T* u) {
  T s = 0;
  for (int j = 0; j < K; ++j) s += v[j] * v[j];
  const T d = std::max(std::sqrt(s), T(kGuard));
  for (int j = 0; j < K; ++j) u[j] = v[j] / d;
  return d;
}

// Back through u = v / d (d = max(|v|, guard)): dv = (gu - u (u.gu)) / d, or gu / d at the guard.
template <class T, int K>
void unit_backward(const T* u, T d, const T* gu, T* gv) {
  T ug = 0;
  for (int j = 0; j < K; ++j) ug += u[j] * gu[j];
  const bool guarded = d <= T(kGuard);
  for (int j = 0; j < K; ++j) gv[j] += (gu[j] - (guarded ? T(0) : u[j] * ug)) / d;
}

// ---- axis_angle_to_matrix (Rodrigues), inputs {axis [..,3], angle [..]} ----
//   R = c I + s [u]x + (1-c) u u^T,  c = cos t, s = sin t, u = a/|a|
//   dt   = -s tr(G) + c u.w + s u^T G u,        w = (G21-G12, G02-G20, G10-G01)
//   du_k = s w_k + (1-c) ((G u)_k + (G^T u)_k),  then da through u = a/|a|
template <class T>
void rodrigues(const T* u, T th, T* R) {
  const T c = std::cos(th), s = std::sin(th), C = T(1) - c;
  R[0] = c + C * u[0] * u[0], R[1] = C * u[0] * u[1] - s * u[2], R[2] = C * u[0] * u[2] + s * u[1];
  R[3] = C * u[0] * u[1] + s * u[2], R[4] = c + C * u[1] * u[1], R[5] = C * u[1] * u[2] - s * u[0];
  R[6] = C * u[0] * u[2] - s * u[1], R[7] = C * u[1] * u[2] + s * u[0], R[8] = c + C * u[2] * u[2];
}

RowBroadcast axis_angle_map(const Shape& axis, const Shape& angle) {
  const char* op = "axis_angle_to_matrix";
  if (axis.rank < 1 || axis[-1] != 3)
    shape_error(op, "axis " + axis.str() + " is not [..,3] (angle " + angle.str() + ")");
  return row_broadcast(op, leading(axis, 1), angle, axis, angle);
}

template <class T>
void axis_angle_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& na = t.input(n, 0);
  const Node<T>& nt = t.input(n, 1);
  const RowBroadcast m = axis_angle_map(na.shape, nt.shape);
  T *ga = na.grad, *gt = nt.grad;
  const bool exclusive = (!ga || m.a_full) && (!gt || m.b_full);
  for_rows(m, exclusive, 60, [&](int64_t r, int64_t ra, int64_t rt) {
    const T* G = n.grad + r * 9;
    T u[3];
    const T d = unit<T, 3>(na.value + ra * 3, u);
    const T th = nt.value[rt];
    const T c = std::cos(th), s = std::sin(th), C = T(1) - c;
    const T w[3] = {G[7] - G[5], G[2] - G[6], G[3] - G[1]};
    T Gu[3], GTu[3];
    for (int i = 0; i < 3; ++i) {
      Gu[i] = G[i * 3] * u[0] + G[i * 3 + 1] * u[1] + G[i * 3 + 2] * u[2];
      GTu[i] = G[i] * u[0] + G[3 + i] * u[1] + G[6 + i] * u[2];
    }
    if (gt) {
      const T tr = G[0] + G[4] + G[8];
      const T uw = u[0] * w[0] + u[1] * w[1] + u[2] * w[2];
      const T uGu = u[0] * Gu[0] + u[1] * Gu[1] + u[2] * Gu[2];
      gt[rt] += -s * tr + c * uw + s * uGu;
    }
    if (ga) {
      T gu[3];
      for (int k = 0; k < 3; ++k) gu[k] = s * w[k] + C * (Gu[k] + GTu[k]);
      unit_backward<T, 3>(u, d, gu, ga + ra * 3);
    }
  });
}

template <class T>
Var<T> axis_angle_impl(Var<T> axis, Var<T> angle) {
  const char* op = "axis_angle_to_matrix";
  Tape<T>& t = tape_of<T>(op, {axis, angle});
  const RowBroadcast m = axis_angle_map(axis.shape(), angle.shape());
  const uint32_t id = t.add_node(op, with_tail(op, m.out, {3, 3}), {axis, angle}, &axis_angle_backward<T>);
  Node<T>& n = t.node(id);
  const T* av = t.input(n, 0).value;
  const T* tv = t.input(n, 1).value;
  T* y = n.value;
  for_rows(m, true, 40, [&](int64_t r, int64_t ra, int64_t rt) {
    T u[3];
    unit<T, 3>(av + ra * 3, u);
    rodrigues(u, tv[rt], y + r * 9);
  });
  return t.finish(id);
}

// ---- rot_y: R = [[c,0,s],[0,1,0],[-s,0,c]];  dt = -s G00 + c G02 - c G20 - s G22 ----
template <class T>
void rot_y_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  for (int64_t r = 0; r < in.numel(); ++r) {
    const T* G = n.grad + r * 9;
    const T c = std::cos(in.value[r]), s = std::sin(in.value[r]);
    in.grad[r] += -s * G[0] + c * G[2] - c * G[6] - s * G[8];
  }
}

template <class T>
Var<T> rot_y_impl(Var<T> angle) {
  const char* op = "rot_y";
  Tape<T>& t = tape_of<T>(op, {angle});
  const uint32_t id = t.add_node(op, with_tail(op, angle.shape(), {3, 3}), {angle}, &rot_y_backward<T>);
  Node<T>& n = t.node(id);
  const T* a = t.input(n, 0).value;
  for (int64_t r = 0; r < n.numel() / 9; ++r) {
    const T c = std::cos(a[r]), s = std::sin(a[r]);
    T* R = n.value + r * 9;
    R[0] = c, R[1] = 0, R[2] = s;
    R[3] = 0, R[4] = 1, R[5] = 0;
    R[6] = -s, R[7] = 0, R[8] = c;
  }
  return t.finish(id);
}

// ---- quat_to_matrix, (w,x,y,z) = q/|q|:
//   R = [[1-2(y²+z²), 2(xy-wz), 2(xz+wy)], [2(xy+wz), 1-2(x²+z²), 2(yz-wx)], [2(xz-wy), 2(yz+wx), 1-2(x²+y²)]]
//   the partials of each entry, then back through the normalisation ----
template <class T>
void quat_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  for (int64_t r = 0; r < n.numel() / 9; ++r) {
    const T* G = n.grad + r * 9;
    T q[4];
    const T d = unit<T, 4>(in.value + r * 4, q);
    const T w = q[0], x = q[1], y = q[2], z = q[3];
    T gq[4];
    gq[0] = 2 * (-z * G[1] + y * G[2] + z * G[3] - x * G[5] - y * G[6] + x * G[7]);
    gq[1] = 2 * (y * G[1] + z * G[2] + y * G[3] - 2 * x * G[4] - w * G[5] + z * G[6] + w * G[7] - 2 * x * G[8]);
    gq[2] = 2 * (-2 * y * G[0] + x * G[1] + w * G[2] + x * G[3] + z * G[5] - w * G[6] + z * G[7] - 2 * y * G[8]);
    gq[3] = 2 * (-2 * z * G[0] - w * G[1] + x * G[2] + w * G[3] - 2 * z * G[4] + y * G[5] + x * G[6] + y * G[7]);
    unit_backward<T, 4>(q, d, gq, in.grad + r * 4);
  }
}

template <class T>
Var<T> quat_impl(Var<T> qv) {
  const char* op = "quat_to_matrix";
  Tape<T>& t = tape_of<T>(op, {qv});
  if (qv.shape().rank < 1 || qv.shape()[-1] != 4) shape_error(op, "quaternion " + qv.shape().str() + " is not [..,4]");
  const uint32_t id = t.add_node(op, with_tail(op, leading(qv.shape(), 1), {3, 3}), {qv}, &quat_backward<T>);
  Node<T>& n = t.node(id);
  const T* src = t.input(n, 0).value;
  for (int64_t r = 0; r < n.numel() / 9; ++r) {
    T q[4];
    unit<T, 4>(src + r * 4, q);
    const T w = q[0], x = q[1], y = q[2], z = q[3];
    T* R = n.value + r * 9;
    R[0] = 1 - 2 * (y * y + z * z), R[1] = 2 * (x * y - w * z), R[2] = 2 * (x * z + w * y);
    R[3] = 2 * (x * y + w * z), R[4] = 1 - 2 * (x * x + z * z), R[5] = 2 * (y * z - w * x);
    R[6] = 2 * (x * z - w * y), R[7] = 2 * (y * z + w * x), R[8] = 1 - 2 * (x * x + y * y);
  }
  return t.finish(id);
}

// ---- matrix_to_quat (Shepperd): the branch k of the largest of tr, R00, R11, R22 keeps the
// square root away from zero. s = 2 sqrt(1 + c . diag(R)) with c = (1,1,1), (1,-1,-1),
// (-1,1,-1), (-1,-1,1); component k is s/4, each other one (R[i] +- R[j]) / s; then the sign
// making w >= 0. Backward: ds/dR_ii = 2 c_i / s, d(num/s) = dnum/s - num ds/s^2 ----
struct QuatBranch {
  int k;  // 0 = w, 1 = x, 2 = y, 3 = z: the component s/4
  int c[3];
  int i[4], j[4], sj[4];  // other components: (R[i] + sj R[j]) / s; unused at k
};
constexpr QuatBranch kQuatBranches[4] = {
    {0, {1, 1, 1}, {0, 7, 2, 3}, {0, 5, 6, 1}, {0, -1, -1, -1}},
    {1, {1, -1, -1}, {7, 0, 1, 2}, {5, 0, 3, 6}, {-1, 0, 1, 1}},
    {2, {-1, 1, -1}, {2, 1, 0, 5}, {6, 3, 0, 7}, {-1, 1, 0, 1}},
    {3, {-1, -1, 1}, {3, 2, 5, 0}, {1, 6, 7, 0}, {-1, 1, 1, 0}},
};

template <class T>
const QuatBranch& quat_branch(const T* R) {
  const T v[4] = {R[0] + R[4] + R[8], R[0], R[4], R[8]};
  int k = 0;
  for (int b = 1; b < 4; ++b)
    if (v[b] > v[k]) k = b;
  return kQuatBranches[k];
}

// q (4) from R (9); returns s and the sign applied.
template <class T>
T quat_from(const T* R, const QuatBranch& b, T* q, T& sign) {
  const T s = T(2) * std::sqrt(std::max(T(1) + b.c[0] * R[0] + b.c[1] * R[4] + b.c[2] * R[8], T(1e-24)));
  for (int o = 0; o < 4; ++o) q[o] = o == b.k ? s / T(4) : (R[b.i[o]] + b.sj[o] * R[b.j[o]]) / s;
  sign = q[0] < 0 ? T(-1) : T(1);
  for (int o = 0; o < 4; ++o) q[o] *= sign;
  return s;
}

template <class T>
void matrix_quat_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  for (int64_t r = 0; r < n.numel() / 4; ++r) {
    const T* R = in.value + r * 9;
    T* gR = in.grad + r * 9;
    const QuatBranch& b = quat_branch(R);
    T q[4], sign;
    const T s = quat_from(R, b, q, sign);
    T gs = 0;
    for (int o = 0; o < 4; ++o) {
      const T g = sign * n.grad[r * 4 + o];
      if (o == b.k) {
        gs += g / T(4);
        continue;
      }
      const T num = R[b.i[o]] + b.sj[o] * R[b.j[o]];
      gR[b.i[o]] += g / s;
      gR[b.j[o]] += b.sj[o] * g / s;
      gs -= g * num / (s * s);
    }
    for (int d = 0; d < 3; ++d) gR[4 * d] += gs * T(2) * b.c[d] / s;
  }
}

template <class T>
Var<T> matrix_quat_impl(Var<T> rv) {
  const char* op = "matrix_to_quat";
  Tape<T>& t = tape_of<T>(op, {rv});
  const Shape& rs = rv.shape();
  if (rs.rank < 2 || rs[-1] != 3 || rs[-2] != 3) shape_error(op, "matrix " + rs.str() + " is not [..,3,3]");
  const uint32_t id = t.add_node(op, with_tail(op, leading(rs, 2), {4}), {rv}, &matrix_quat_backward<T>);
  Node<T>& n = t.node(id);
  const T* src = t.input(n, 0).value;
  for (int64_t r = 0; r < n.numel() / 4; ++r) {
    T sign;
    quat_from(src + r * 9, quat_branch(src + r * 9), n.value + r * 4, sign);
  }
  return t.finish(id);
}

// ---- rigid motion of a point cloud, inputs {P, R} or {P, R, t, c}:
//   y = R (p - c) + c + t  (c = t = 0 for rotate_points), q = p - c
//   dp = R^T g,  dR += g q^T,  dt += g,  dc += g - R^T g
// ip = batches, points, which inputs carry a batch (bits P, R, t, c), has t and c ----
struct RigidLayout {
  int64_t batches = 1, points = 0;
  bool pb = false, rb = false, tb = false, cb = false;
  bool any_batch() const { return pb || rb || tb || cb; }
};

RigidLayout rigid_layout(const char* op, const Shape& p, const Shape& r, const Shape* t, const Shape* c) {
  auto fail = [&](const std::string& why) {
    std::string all = "points " + p.str() + ", rotation " + r.str();
    if (t) all += ", translation " + t->str() + ", pivot " + c->str();
    shape_error(op, all + ": " + why);
  };
  RigidLayout L;
  if (!((p.rank == 2 || p.rank == 3) && p[-1] == 3)) fail("points are not [n,3] or [b,n,3]");
  if (!((r.rank == 2 || r.rank == 3) && r[-1] == 3 && r[-2] == 3)) fail("rotation is not [3,3] or [b,3,3]");
  if (t && !((t->rank == 1 || t->rank == 2) && (*t)[-1] == 3)) fail("translation is not [3] or [b,3]");
  if (c && !((c->rank == 1 || c->rank == 2) && (*c)[-1] == 3)) fail("pivot is not [3] or [b,3]");
  L.points = p[-2];
  L.pb = p.rank == 3, L.rb = r.rank == 3, L.tb = t && t->rank == 2, L.cb = c && c->rank == 2;
  int64_t b = -1;
  auto batch = [&](bool has, int64_t d) {
    if (!has) return;
    if (b >= 0 && d != b) fail("batch sizes differ");
    b = d;
  };
  batch(L.pb, p[0]);
  batch(L.rb, r[0]);
  batch(L.tb, t ? (*t)[0] : 0);
  batch(L.cb, c ? (*c)[0] : 0);
  L.batches = b < 0 ? 1 : b;
  return L;
}

RigidLayout layout_of(const int64_t* ip) {
  RigidLayout L;
  L.batches = ip[0], L.points = ip[1];
  L.pb = ip[2] & 1, L.rb = ip[2] & 2, L.tb = ip[2] & 4, L.cb = ip[2] & 8;
  return L;
}

template <class T>
void rigid_backward(Tape<T>& tp, const Node<T>& n) {
  const RigidLayout L = layout_of(n.ip);
  const bool has_tc = n.ip[3] != 0;
  const Node<T>& np = tp.input(n, 0);
  const Node<T>& nr = tp.input(n, 1);
  const Node<T>* nt = has_tc ? &tp.input(n, 2) : nullptr;
  const Node<T>* nc = has_tc ? &tp.input(n, 3) : nullptr;
  T* gp = np.grad;
  T* gr = nr.grad;
  T* gt = nt ? nt->grad : nullptr;
  T* gc = nc ? nc->grad : nullptr;
  const int64_t N = L.points;
  for (int64_t b = 0; b < L.batches; ++b) {
    const T* P = np.value + (L.pb ? b * N * 3 : 0);
    const T* R = nr.value + (L.rb ? b * 9 : 0);
    const T* c = nc ? nc->value + (L.cb ? b * 3 : 0) : nullptr;
    const T* G = n.grad + b * N * 3;
    T* gpb = gp ? gp + (L.pb ? b * N * 3 : 0) : nullptr;
    T dR[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, dg[3] = {0, 0, 0}, dRg[3] = {0, 0, 0};
    for (int64_t i = 0; i < N; ++i) {
      const T* g = G + i * 3;
      const T* p = P + i * 3;
      const T rtg[3] = {R[0] * g[0] + R[3] * g[1] + R[6] * g[2], R[1] * g[0] + R[4] * g[1] + R[7] * g[2],
                        R[2] * g[0] + R[5] * g[1] + R[8] * g[2]};
      if (gpb)
        for (int j = 0; j < 3; ++j) gpb[i * 3 + j] += rtg[j];
      if (gr) {
        const T q[3] = {c ? p[0] - c[0] : p[0], c ? p[1] - c[1] : p[1], c ? p[2] - c[2] : p[2]};
        for (int a = 0; a < 3; ++a)
          for (int j = 0; j < 3; ++j) dR[a * 3 + j] += g[a] * q[j];
      }
      for (int j = 0; j < 3; ++j) dg[j] += g[j], dRg[j] += rtg[j];
    }
    if (gr)
      for (int k = 0; k < 9; ++k) gr[(L.rb ? b * 9 : 0) + k] += dR[k];
    if (gt)
      for (int j = 0; j < 3; ++j) gt[(L.tb ? b * 3 : 0) + j] += dg[j];
    if (gc)
      for (int j = 0; j < 3; ++j) gc[(L.cb ? b * 3 : 0) + j] += dg[j] - dRg[j];
  }
}

template <class T>
Var<T> rigid_impl(const char* op, Var<T> p, Var<T> r, const Var<T>* t, const Var<T>* c) {
  Tape<T>& tp = t ? tape_of<T>(op, {p, r, *t, *c}) : tape_of<T>(op, {p, r});
  const Shape ts = t ? t->shape() : Shape{}, cs = c ? c->shape() : Shape{};
  const RigidLayout L = rigid_layout(op, p.shape(), r.shape(), t ? &ts : nullptr, c ? &cs : nullptr);
  const Shape out = L.any_batch() ? Shape{L.batches, L.points, 3} : Shape{L.points, 3};
  const Var<T> ins[4] = {p, r, t ? *t : p, c ? *c : p};
  const uint32_t id = tp.add_node(op, out, std::span<const Var<T>>(ins, t ? 4 : 2), &rigid_backward<T>);
  Node<T>& n = tp.node(id);
  n.ip[0] = L.batches, n.ip[1] = L.points;
  n.ip[2] = (L.pb ? 1 : 0) | (L.rb ? 2 : 0) | (L.tb ? 4 : 0) | (L.cb ? 8 : 0);
  n.ip[3] = t ? 1 : 0;
  const T* P = tp.input(n, 0).value;
  const T* R = tp.input(n, 1).value;
  const T* tv = t ? tp.input(n, 2).value : nullptr;
  const T* cv = t ? tp.input(n, 3).value : nullptr;
  T* y = n.value;
  const int64_t N = L.points;
  parallel_for(
      0, L.batches * N,
      [&](int64_t row) {
        const int64_t b = row / N, i = row % N;
        const T* pr = P + (L.pb ? b * N * 3 : 0) + i * 3;
        const T* Rb = R + (L.rb ? b * 9 : 0);
        T q[3] = {pr[0], pr[1], pr[2]}, off[3] = {0, 0, 0};
        if (cv) {
          const T* cb = cv + (L.cb ? b * 3 : 0);
          const T* tb = tv + (L.tb ? b * 3 : 0);
          for (int j = 0; j < 3; ++j) q[j] -= cb[j], off[j] = cb[j] + tb[j];
        }
        T* yr = y + row * 3;
        for (int a = 0; a < 3; ++a) yr[a] = Rb[a * 3] * q[0] + Rb[a * 3 + 1] * q[1] + Rb[a * 3 + 2] * q[2] + off[a];
      },
      kParallelMin / 16);
  return tp.finish(id);
}

}  // namespace

template <class T>
Var<T> axis_angle_to_matrix(Var<T> axis, Var<T> angle) {
  return axis_angle_impl(axis, angle);
}
template <class T>
Var<T> rot_y(Var<T> angle) {
  return rot_y_impl(angle);
}
template <class T>
Var<T> quat_to_matrix(Var<T> q) {
  return quat_impl(q);
}
template <class T>
Var<T> matrix_to_quat(Var<T> r) {
  return matrix_quat_impl(r);
}
template <class T>
Var<T> rotate_points(Var<T> p, Var<T> r) {
  return rigid_impl<T>("rotate_points", p, r, nullptr, nullptr);
}
template <class T>
Var<T> transform_points(Var<T> p, Var<T> r, Var<T> t, Var<T> pivot) {
  return rigid_impl<T>("transform_points", p, r, &t, &pivot);
}

#define UKMD_INSTANTIATE(T)                             \
  template Var<T> axis_angle_to_matrix(Var<T>, Var<T>); \
  template Var<T> rot_y(Var<T>);                        \
  template Var<T> quat_to_matrix(Var<T>);               \
  template Var<T> matrix_to_quat(Var<T>);               \
  template Var<T> rotate_points(Var<T>, Var<T>);        \
  template Var<T> transform_points(Var<T>, Var<T>, Var<T>, Var<T>);
UKMD_INSTANTIATE(float)
UKMD_INSTANTIATE(double)
#undef UKMD_INSTANTIATE

}  // namespace ukmd::ad
