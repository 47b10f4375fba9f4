#include "ukmd/autodiff/ops/chamfer.h"

#include <string>
#include <type_traits>

#include "axis_util.h"
#include "ukmd/engine/chamfer.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::ad {
namespace {

using detail::shape_error;

struct Layout {
  int64_t b, n, m;
  bool batched;
};

Layout layout(const Shape& x, const Shape& y) {
  const char* op = "chamfer";
  const bool ok =
      x.rank == y.rank && (x.rank == 2 || x.rank == 3) && x[-1] == 3 && y[-1] == 3 && (x.rank == 2 || x[0] == y[0]);
  if (!ok) shape_error(op, "X " + x.str() + " and Y " + y.str() + " are not [n,3],[m,3] or [b,n,3],[b,m,3]");
  const bool batched = x.rank == 3;
  const Layout L{batched ? x[0] : 1, x[-2], y[-2], batched};
  if (L.n == 0 || L.m == 0 || L.b == 0) shape_error(op, "empty cloud: X " + x.str() + ", Y " + y.str());
  return L;
}

// idx layout: b*n indices x -> y (local to the pair), then b*m indices y -> x.
template <class T>
void chamfer_backward(Tape<T>& t, const Node<T>& nd) {
  const Node<T>& nx = t.input(nd, 0);
  const Node<T>& ny = t.input(nd, 1);
  const Layout L = layout(nx.shape, ny.shape);
  T *gx = nx.grad, *gy = ny.grad;
  const int32_t* xnn = nd.idx;
  const int32_t* ynn = nd.idx + L.b * L.n;
  parallel_for(
      0, L.b,
      [&](int64_t p) {  // a pair's scatter stays inside its own rows
        chamfer_scatter<T>(nx.value + p * L.n * 3, L.n, ny.value + p * L.m * 3, L.m, xnn + p * L.n, ynn + p * L.m,
                           nd.grad[p], gx ? gx + p * L.n * 3 : nullptr, gy ? gy + p * L.m * 3 : nullptr);
      },
      2);
}

template <class T>
Var<T> chamfer_impl(Var<T> x, Var<T> y) {
  const char* op = "chamfer";
  Tape<T>& t = tape_of<T>(op, {x, y});
  const Layout L = layout(x.shape(), y.shape());
  const uint32_t id = t.add_node(op, L.batched ? Shape{L.b} : Shape{}, {x, y}, &chamfer_backward<T>);
  Node<T>& nd = t.node(id);
  nd.idx = t.alloc_index(L.b * (L.n + L.m));
  const T* xv = t.input(nd, 0).value;
  const T* yv = t.input(nd, 1).value;
  if constexpr (std::is_same_v<T, float>) {
    // the engine reads Points; copying 3(n+m) floats is noise beside the O(n m) search
    const Points X = Eigen::Map<const Points>(xv, L.b * L.n, 3);
    const Points Y = Eigen::Map<const Points>(yv, L.b * L.m, 3);
    std::vector<int64_t> xo(size_t(L.b) + 1), yo(size_t(L.b) + 1);
    for (int64_t p = 0; p <= L.b; ++p) xo[size_t(p)] = p * L.n, yo[size_t(p)] = p * L.m;
    ChamferResult r;
    chamfer_forward(X, xo, Y, yo, r);
    std::copy(r.value.begin(), r.value.end(), nd.value);
    std::copy(r.x_nn.begin(), r.x_nn.end(), nd.idx);
    std::copy(r.y_nn.begin(), r.y_nn.end(), nd.idx + L.b * L.n);
  } else {
    parallel_for(
        0, L.b,
        [&](int64_t p) {
          const PointsT<T> X = Eigen::Map<const PointsT<T>>(xv + p * L.n * 3, L.n, 3);
          const PointsT<T> Y = Eigen::Map<const PointsT<T>>(yv + p * L.m * 3, L.m, 3);
          std::vector<int32_t> xnn, ynn;
          nd.value[p] = chamfer_reference<T>(X, Y, &xnn, &ynn);
          std::copy(xnn.begin(), xnn.end(), nd.idx + p * L.n);
          std::copy(ynn.begin(), ynn.end(), nd.idx + L.b * L.n + p * L.m);
        },
        2);
  }
  return t.finish(id);
}

}  // namespace

template <class T>
Var<T> chamfer(Var<T> x, Var<T> y) {
  return chamfer_impl(x, y);
}

template Var<float> chamfer(Var<float>, Var<float>);
template Var<double> chamfer(Var<double>, Var<double>);

}  // namespace ukmd::ad
