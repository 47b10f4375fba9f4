#include "ukmd/autodiff/ops/penetration.h"

#include <string>

#include "axis_util.h"

namespace ukmd::ad {
namespace {

using detail::shape_error;

enum Kind : int64_t { kCollision = 0, kBoxDetach = 1, kContact = 2 };

void need(const char* op, const Shape& s, const Shape& want, const char* what) {
  if (s != want) shape_error(op, std::string(what) + " is " + s.str() + ", expected " + want.str());
}
void need_cloud(const char* op, const Shape& s, const char* what) {
  if (s.rank != 2 || s[-1] != 3 || s[0] == 0)
    shape_error(op, std::string(what) + " " + s.str() + " is not [n,3], n > 0");
}

// Saved on the node: p = {divisor, threshold, contact_r}, ip = {kind, motion type,
// #fractions, box_detach_k | contact_k}; saved = fractions, then R (row-major) for box kinds.
template <class T>
void save_options(Tape<T>& t, Node<T>& n, Kind kind, MotionType type, const SweepOptions<T>& opt, const Mat3T<T>* R) {
  const auto nf = static_cast<int64_t>(opt.fractions.size());
  if (nf == 0) shape_error(n.op, "no sweep fractions");
  n.p[0] = double(opt.path_divisor), n.p[1] = double(opt.pen_threshold), n.p[2] = double(opt.contact_r);
  n.ip[0] = kind, n.ip[1] = static_cast<int64_t>(type), n.ip[2] = nf;
  n.ip[3] = kind == kContact ? opt.contact_k : opt.box_detach_k;
  n.saved = t.alloc(nf + 9);
  for (int64_t i = 0; i < nf; ++i) n.saved[i] = opt.fractions[size_t(i)];
  for (int i = 0; i < 9; ++i) n.saved[nf + i] = R ? (*R)(i / 3, i % 3) : T(0);
}

template <class T>
SweepOptions<T> load_options(const Node<T>& n) {
  SweepOptions<T> o;
  o.fractions.assign(n.saved, n.saved + n.ip[2]);
  o.path_divisor = T(n.p[0]), o.pen_threshold = T(n.p[1]), o.contact_r = T(n.p[2]);
  o.box_detach_k = o.contact_k = n.ip[3];
  return o;
}

template <class T>
Vec3T<T> vec3(const T* v) {
  return Vec3T<T>(v[0], v[1], v[2]);
}
template <class T>
void add3(T* g, const Vec3T<T>& v) {
  if (g)
    for (int d = 0; d < 3; ++d) g[d] += v(d);
}

// Runs the engine term for node n; with g != 0 and want_grad, also accumulates into the
// inputs' gradients.
template <class T>
T run(Tape<T>& t, const Node<T>& n, bool want_grad, T g) {
  const SweepOptions<T> o = load_options(n);
  const auto kind = static_cast<Kind>(n.ip[0]);
  const int base = kind == kContact ? 2 : 1;  // first motion input
  const Node<T>& na = t.input(n, base);
  const Node<T>& np = t.input(n, base + 1);
  const Node<T>& nt = t.input(n, base + 2);
  BoxMotion<T> m{static_cast<MotionType>(n.ip[1]), vec3(na.value), vec3(np.value), nt.value[0]};
  MotionGrad<T> mg;
  MotionGrad<T>* gp = want_grad ? &mg : nullptr;
  T v;
  const Node<T>& n0 = t.input(n, 0);
  const PointsT<T> X = Eigen::Map<const PointsT<T>>(n0.value, n0.shape[0], 3);
  PointsT<T> dX;
  PointsT<T>* dXp = nullptr;
  if (want_grad && n0.grad) dX = PointsT<T>::Zero(X.rows(), 3), dXp = &dX;
  if (kind == kContact) {
    const Node<T>& n1 = t.input(n, 1);
    const PointsT<T> Cb = Eigen::Map<const PointsT<T>>(n1.value, n1.shape[0], 3);
    PointsT<T> dCb;
    PointsT<T>* dCbp = nullptr;
    if (want_grad && n1.grad) dCb = PointsT<T>::Zero(Cb.rows(), 3), dCbp = &dCb;
    v = swept_contact_detach<T>(X, Cb, m, o, gp, dXp, dCbp, g);
    if (dCbp)
      for (int64_t i = 0; i < 3 * Cb.rows(); ++i) n1.grad[i] += dCb.data()[i];
  } else {
    const Node<T>& nc = t.input(n, 4);
    const Node<T>& nz = t.input(n, 5);
    const T* r = n.saved + n.ip[2];
    Mat3T<T> R;
    R << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
    const OrientedBox<T> box(R, vec3(nc.value), vec3(nz.value));
    v = kind == kCollision ? swept_collision<T>(X, box, m, o, gp, dXp, g)
                           : swept_box_detach<T>(X, box, m, o, gp, dXp, g);
    if (gp) add3(nc.grad, mg.centre), add3(nz.grad, mg.extents);
  }
  if (gp) {
    add3(na.grad, mg.axis);
    add3(np.grad, mg.pivot);
    if (nt.grad) nt.grad[0] += mg.amount;
  }
  if (dXp)
    for (int64_t i = 0; i < 3 * X.rows(); ++i) n0.grad[i] += dX.data()[i];
  return v;
}

template <class T>
void sweep_backward(Tape<T>& t, const Node<T>& n) {
  run(t, n, true, n.grad[0]);
}

template <class T>
Var<T> box_term(const char* op, Kind kind, Var<T> points, Var<T> axis, Var<T> pivot, Var<T> amount, Var<T> centre,
                Var<T> extents, const Mat3T<T>& R, MotionType type, const SweepOptions<T>& opt) {
  Tape<T>& t = tape_of<T>(op, {points, axis, pivot, amount, centre, extents});
  need_cloud(op, points.shape(), "points");
  need(op, axis.shape(), Shape{3}, "axis");
  need(op, pivot.shape(), Shape{3}, "pivot");
  need(op, amount.shape(), Shape{}, "amount");
  need(op, centre.shape(), Shape{3}, "centre");
  need(op, extents.shape(), Shape{3}, "extents");
  const uint32_t id = t.add_node(op, Shape{}, {points, axis, pivot, amount, centre, extents}, &sweep_backward<T>);
  Node<T>& n = t.node(id);
  save_options(t, n, kind, type, opt, &R);
  n.value[0] = run(t, n, false, T(1));
  return t.finish(id);
}

}  // namespace

template <class T>
Var<T> swept_collision(Var<T> points, Var<T> axis, Var<T> pivot, Var<T> amount, Var<T> centre, Var<T> extents,
                       const Mat3T<T>& R, MotionType type, const SweepOptions<T>& opt) {
  return box_term("swept_collision", kCollision, points, axis, pivot, amount, centre, extents, R, type, opt);
}

template <class T>
Var<T> swept_box_detach(Var<T> points, Var<T> axis, Var<T> pivot, Var<T> amount, Var<T> centre, Var<T> extents,
                        const Mat3T<T>& R, MotionType type, const SweepOptions<T>& opt) {
  return box_term("swept_box_detach", kBoxDetach, points, axis, pivot, amount, centre, extents, R, type, opt);
}

template <class T>
Var<T> swept_contact_detach(Var<T> cm, Var<T> cb, Var<T> axis, Var<T> pivot, Var<T> angle, const SweepOptions<T>& opt) {
  const char* op = "swept_contact_detach";
  Tape<T>& t = tape_of<T>(op, {cm, cb, axis, pivot, angle});
  need_cloud(op, cm.shape(), "cm");
  need_cloud(op, cb.shape(), "cb");
  need(op, axis.shape(), Shape{3}, "axis");
  need(op, pivot.shape(), Shape{3}, "pivot");
  need(op, angle.shape(), Shape{}, "angle");
  const uint32_t id = t.add_node(op, Shape{}, {cm, cb, axis, pivot, angle}, &sweep_backward<T>);
  Node<T>& n = t.node(id);
  save_options<T>(t, n, kContact, MotionType::kRotation, opt, nullptr);
  n.value[0] = run(t, n, false, T(1));
  return t.finish(id);
}

#define UKMD_INSTANTIATE(T)                                                                                     \
  template Var<T> swept_collision(Var<T>, Var<T>, Var<T>, Var<T>, Var<T>, Var<T>, const Mat3T<T>&, MotionType,  \
                                  const SweepOptions<T>&);                                                      \
  template Var<T> swept_box_detach(Var<T>, Var<T>, Var<T>, Var<T>, Var<T>, Var<T>, const Mat3T<T>&, MotionType, \
                                   const SweepOptions<T>&);                                                     \
  template Var<T> swept_contact_detach(Var<T>, Var<T>, Var<T>, Var<T>, Var<T>, const SweepOptions<T>&);
UKMD_INSTANTIATE(float)
UKMD_INSTANTIATE(double)
#undef UKMD_INSTANTIATE

}  // namespace ukmd::ad
