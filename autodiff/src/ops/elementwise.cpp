#include "ukmd/autodiff/ops/elementwise.h"

#include <cmath>

#include "ukmd/engine/parallel.h"

namespace ukmd::ad {
namespace {

constexpr int64_t kParallelMin = 1 << 15;  // below this the fork costs more than it saves

// ---- unary: each functor gives f(x) and df/dx from x, y = f(x) and the op parameters ----
// clang-format off
struct Neg { static constexpr const char* name = "neg";
  template <class T> static T f(T x, const double*) { return -x; }
  template <class T> static T df(T, T, const double*) { return T(-1); } };
struct Exp { static constexpr const char* name = "exp";  // d e^x = e^x
  template <class T> static T f(T x, const double*) { return std::exp(x); }
  template <class T> static T df(T, T y, const double*) { return y; } };
struct Log { static constexpr const char* name = "log";  // d log x = 1/x
  template <class T> static T f(T x, const double*) { return std::log(x); }
  template <class T> static T df(T x, T, const double*) { return T(1) / x; } };
struct Sqrt { static constexpr const char* name = "sqrt";  // d sqrt x = 1/(2 sqrt x)
  template <class T> static T f(T x, const double*) { return std::sqrt(x); }
  template <class T> static T df(T, T y, const double*) { return T(0.5) / y; } };
struct Abs { static constexpr const char* name = "abs";  // sign(x), 0 at 0
  template <class T> static T f(T x, const double*) { return std::abs(x); }
  template <class T> static T df(T x, T, const double*) { return x > 0 ? T(1) : (x < 0 ? T(-1) : T(0)); } };
struct Square { static constexpr const char* name = "square";
  template <class T> static T f(T x, const double*) { return x * x; }
  template <class T> static T df(T x, T, const double*) { return T(2) * x; } };
struct Reciprocal { static constexpr const char* name = "reciprocal";  // d 1/x = -1/x^2
  template <class T> static T f(T x, const double*) { return T(1) / x; }
  template <class T> static T df(T, T y, const double*) { return -y * y; } };
struct Sin { static constexpr const char* name = "sin";
  template <class T> static T f(T x, const double*) { return std::sin(x); }
  template <class T> static T df(T x, T, const double*) { return std::cos(x); } };
struct Cos { static constexpr const char* name = "cos";
  template <class T> static T f(T x, const double*) { return std::cos(x); }
  template <class T> static T df(T x, T, const double*) { return -std::sin(x); } };
struct Asin { static constexpr const char* name = "asin";  // 1/sqrt(1 - x^2), |x| < 1
  template <class T> static T f(T x, const double*) { return std::asin(x); }
  template <class T> static T df(T x, T, const double*) { return T(1) / std::sqrt(T(1) - x * x); } };
struct Acos { static constexpr const char* name = "acos";  // -1/sqrt(1 - x^2), |x| < 1
  template <class T> static T f(T x, const double*) { return std::acos(x); }
  template <class T> static T df(T x, T, const double*) { return T(-1) / std::sqrt(T(1) - x * x); } };
struct Atan { static constexpr const char* name = "atan";  // 1/(1 + x^2)
  template <class T> static T f(T x, const double*) { return std::atan(x); }
  template <class T> static T df(T x, T, const double*) { return T(1) / (T(1) + x * x); } };
struct Tanh { static constexpr const char* name = "tanh";  // 1 - tanh^2
  template <class T> static T f(T x, const double*) { return std::tanh(x); }
  template <class T> static T df(T, T y, const double*) { return T(1) - y * y; } };
struct Sigmoid { static constexpr const char* name = "sigmoid";  // s (1 - s)
  template <class T> static T f(T x, const double*) { return T(1) / (T(1) + std::exp(-x)); }
  template <class T> static T df(T, T y, const double*) { return y * (T(1) - y); } };
struct Relu { static constexpr const char* name = "relu";
  template <class T> static T f(T x, const double*) { return x > 0 ? x : T(0); }
  template <class T> static T df(T x, T, const double*) { return x > 0 ? T(1) : T(0); } };
struct LeakyRelu { static constexpr const char* name = "leaky_relu";  // p[0] = negative slope
  template <class T> static T f(T x, const double* p) { return x > 0 ? x : T(p[0]) * x; }
  template <class T> static T df(T x, T, const double* p) { return x > 0 ? T(1) : T(p[0]); } };
struct Clamp { static constexpr const char* name = "clamp";  // p = lo, hi
  template <class T> static T f(T x, const double* p) { return x < T(p[0]) ? T(p[0]) : (x > T(p[1]) ? T(p[1]) : x); }
  template <class T> static T df(T x, T, const double* p) { return (x >= T(p[0]) && x <= T(p[1])) ? T(1) : T(0); } };
struct AddScalar { static constexpr const char* name = "add_scalar";
  template <class T> static T f(T x, const double* p) { return x + T(p[0]); }
  template <class T> static T df(T, T, const double*) { return T(1); } };
struct MulScalar { static constexpr const char* name = "mul_scalar";
  template <class T> static T f(T x, const double* p) { return x * T(p[0]); }
  template <class T> static T df(T, T, const double* p) { return T(p[0]); } };
struct PowScalar { static constexpr const char* name = "pow_scalar";  // d x^e = e x^(e-1)
  template <class T> static T f(T x, const double* p) { return std::pow(x, T(p[0])); }
  template <class T> static T df(T x, T, const double* p) { return T(p[0]) * std::pow(x, T(p[0] - 1)); } };
// clang-format on

template <class T, class Fn>
void unary_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& in = t.input(n, 0);
  if (!in.grad) return;
  const T* x = in.value;
  const T* y = n.value;
  const T* g = n.grad;
  T* gx = in.grad;
  parallel_chunks(
      0, n.numel(),
      [&](int64_t b, int64_t e, int) {
        for (int64_t i = b; i < e; ++i) gx[i] += g[i] * Fn::df(x[i], y[i], n.p);
      },
      kParallelMin);
}

template <class T, class Fn>
Var<T> unary(Var<T> x, double p0 = 0, double p1 = 0) {
  Tape<T>& t = tape_of<T>(Fn::name, {x});
  const uint32_t id = t.add_node(Fn::name, x.shape(), {x}, &unary_backward<T, Fn>);
  Node<T>& n = t.node(id);
  n.p[0] = p0;
  n.p[1] = p1;
  const T* a = t.input(n, 0).value;
  T* y = n.value;
  parallel_chunks(
      0, n.numel(),
      [&](int64_t b, int64_t e, int) {
        for (int64_t i = b; i < e; ++i) y[i] = Fn::f(a[i], n.p);
      },
      kParallelMin);
  return t.finish(id);
}

// ---- binary with broadcasting: f(a, b) and the partials da, db given a, b and y ----
// clang-format off
struct Add { static constexpr const char* name = "add";
  template <class T> static T f(T a, T b) { return a + b; }
  template <class T> static T da(T, T, T) { return T(1); }
  template <class T> static T db(T, T, T) { return T(1); } };
struct Sub { static constexpr const char* name = "sub";
  template <class T> static T f(T a, T b) { return a - b; }
  template <class T> static T da(T, T, T) { return T(1); }
  template <class T> static T db(T, T, T) { return T(-1); } };
struct Mul { static constexpr const char* name = "mul";
  template <class T> static T f(T a, T b) { return a * b; }
  template <class T> static T da(T, T b, T) { return b; }
  template <class T> static T db(T a, T, T) { return a; } };
struct Div { static constexpr const char* name = "div";  // d(a/b) = da/b - a db/b^2
  template <class T> static T f(T a, T b) { return a / b; }
  template <class T> static T da(T, T b, T) { return T(1) / b; }
  template <class T> static T db(T, T b, T y) { return -y / b; } };
struct Atan2 { static constexpr const char* name = "atan2";  // atan2(a, b): d = (b da - a db)/(a^2 + b^2)
  template <class T> static T f(T a, T b) { return std::atan2(a, b); }
  template <class T> static T da(T a, T b, T) { return b / (a * a + b * b); }
  template <class T> static T db(T a, T b, T) { return -a / (a * a + b * b); } };
struct Minimum { static constexpr const char* name = "minimum";
  template <class T> static T f(T a, T b) { return a <= b ? a : b; }
  template <class T> static T da(T a, T b, T) { return a <= b ? T(1) : T(0); }
  template <class T> static T db(T a, T b, T) { return a <= b ? T(0) : T(1); } };
struct Maximum { static constexpr const char* name = "maximum";
  template <class T> static T f(T a, T b) { return a >= b ? a : b; }
  template <class T> static T da(T a, T b, T) { return a >= b ? T(1) : T(0); }
  template <class T> static T db(T a, T b, T) { return a >= b ? T(0) : T(1); } };
// clang-format on

// Output dims padded to rank 4 and each input's strides over them (0 where it stretches).
struct BroadcastMap {
  int64_t dims[4];
  int64_t sa[4], sb[4];
};

BroadcastMap broadcast_map(const Shape& out, const Shape& a, const Shape& b) {
  BroadcastMap m{};
  auto strides = [&](const Shape& s, int64_t* st) {
    int64_t stride = 1;
    for (int k = 0; k < 4; ++k) {  // from the back
      const int dim_out = 3 - k;
      const int64_t d = k < s.rank ? s.dims[s.rank - 1 - k] : 1;
      st[dim_out] = d == 1 ? 0 : stride;
      stride *= d;
    }
  };
  for (int k = 0; k < 4; ++k) m.dims[3 - k] = k < out.rank ? out.dims[out.rank - 1 - k] : 1;
  strides(a, m.sa);
  strides(b, m.sb);
  return m;
}

// Calls f(i_out, i_a, i_b) for every output element, in order.
template <class F>
void for_each_broadcast(const BroadcastMap& m, F&& f) {
  int64_t i = 0;
  for (int64_t i0 = 0; i0 < m.dims[0]; ++i0)
    for (int64_t i1 = 0; i1 < m.dims[1]; ++i1)
      for (int64_t i2 = 0; i2 < m.dims[2]; ++i2) {
        const int64_t ba = i0 * m.sa[0] + i1 * m.sa[1] + i2 * m.sa[2];
        const int64_t bb = i0 * m.sb[0] + i1 * m.sb[1] + i2 * m.sb[2];
        for (int64_t i3 = 0; i3 < m.dims[3]; ++i3, ++i) f(i, ba + i3 * m.sa[3], bb + i3 * m.sb[3]);
      }
}

template <class T, class Fn>
void binary_backward(Tape<T>& t, const Node<T>& n) {
  const Node<T>& na = t.input(n, 0);
  const Node<T>& nb = t.input(n, 1);
  const T *a = na.value, *b = nb.value, *y = n.value, *g = n.grad;
  T *ga = na.grad, *gb = nb.grad;
  if (na.shape == n.shape && nb.shape == n.shape) {
    parallel_chunks(
        0, n.numel(),
        [&](int64_t lo, int64_t hi, int) {
          for (int64_t i = lo; i < hi; ++i) {
            if (ga) ga[i] += g[i] * Fn::da(a[i], b[i], y[i]);
            if (gb) gb[i] += g[i] * Fn::db(a[i], b[i], y[i]);
          }
        },
        kParallelMin);
    return;
  }
  // Broadcast: serial, since stretched inputs receive sums from many outputs.
  const BroadcastMap m = broadcast_map(n.shape, na.shape, nb.shape);
  for_each_broadcast(m, [&](int64_t i, int64_t ia, int64_t ib) {
    if (ga) ga[ia] += g[i] * Fn::da(a[ia], b[ib], y[i]);
    if (gb) gb[ib] += g[i] * Fn::db(a[ia], b[ib], y[i]);
  });
}

template <class T, class Fn>
Var<T> binary(Var<T> a, Var<T> b) {
  Tape<T>& t = tape_of<T>(Fn::name, {a, b});
  const Shape out = broadcast_shapes(a.shape(), b.shape(), Fn::name);
  const uint32_t id = t.add_node(Fn::name, out, {a, b}, &binary_backward<T, Fn>);
  const Node<T>& n = t.node(id);
  const Node<T>& na = t.input(n, 0);
  const Node<T>& nb = t.input(n, 1);
  const T *pa = na.value, *pb = nb.value;
  T* y = n.value;
  if (na.shape == out && nb.shape == out) {
    parallel_chunks(
        0, n.numel(),
        [&](int64_t lo, int64_t hi, int) {
          for (int64_t i = lo; i < hi; ++i) y[i] = Fn::f(pa[i], pb[i]);
        },
        kParallelMin);
  } else {
    const BroadcastMap m = broadcast_map(out, na.shape, nb.shape);
    for_each_broadcast(m, [&](int64_t i, int64_t ia, int64_t ib) { y[i] = Fn::f(pa[ia], pb[ib]); });
  }
  return t.finish(id);
}

}  // namespace

template <class T>
Var<T> neg(Var<T> x) {
  return unary<T, Neg>(x);
}
template <class T>
Var<T> exp(Var<T> x) {
  return unary<T, Exp>(x);
}
template <class T>
Var<T> log(Var<T> x) {
  return unary<T, Log>(x);
}
template <class T>
Var<T> sqrt(Var<T> x) {
  return unary<T, Sqrt>(x);
}
template <class T>
Var<T> abs(Var<T> x) {
  return unary<T, Abs>(x);
}
template <class T>
Var<T> square(Var<T> x) {
  return unary<T, Square>(x);
}
template <class T>
Var<T> reciprocal(Var<T> x) {
  return unary<T, Reciprocal>(x);
}
template <class T>
Var<T> sin(Var<T> x) {
  return unary<T, Sin>(x);
}
template <class T>
Var<T> cos(Var<T> x) {
  return unary<T, Cos>(x);
}
template <class T>
Var<T> asin(Var<T> x) {
  return unary<T, Asin>(x);
}
template <class T>
Var<T> acos(Var<T> x) {
  return unary<T, Acos>(x);
}
template <class T>
Var<T> atan(Var<T> x) {
  return unary<T, Atan>(x);
}
template <class T>
Var<T> tanh(Var<T> x) {
  return unary<T, Tanh>(x);
}
template <class T>
Var<T> sigmoid(Var<T> x) {
  return unary<T, Sigmoid>(x);
}
template <class T>
Var<T> relu(Var<T> x) {
  return unary<T, Relu>(x);
}
template <class T>
Var<T> leaky_relu(Var<T> x, double slope) {
  return unary<T, LeakyRelu>(x, slope);
}
template <class T>
Var<T> clamp(Var<T> x, double lo, double hi) {
  return unary<T, Clamp>(x, lo, hi);
}
template <class T>
Var<T> add_scalar(Var<T> x, double s) {
  return unary<T, AddScalar>(x, s);
}
template <class T>
Var<T> mul_scalar(Var<T> x, double s) {
  return unary<T, MulScalar>(x, s);
}
template <class T>
Var<T> pow_scalar(Var<T> x, double e) {
  return unary<T, PowScalar>(x, e);
}
template <class T>
Var<T> add(Var<T> a, Var<T> b) {
  return binary<T, Add>(a, b);
}
template <class T>
Var<T> sub(Var<T> a, Var<T> b) {
  return binary<T, Sub>(a, b);
}
template <class T>
Var<T> mul(Var<T> a, Var<T> b) {
  return binary<T, Mul>(a, b);
}
template <class T>
Var<T> div(Var<T> a, Var<T> b) {
  return binary<T, Div>(a, b);
}
template <class T>
Var<T> atan2(Var<T> a, Var<T> b) {
  return binary<T, Atan2>(a, b);
}
template <class T>
Var<T> minimum(Var<T> a, Var<T> b) {
  return binary<T, Minimum>(a, b);
}
template <class T>
Var<T> maximum(Var<T> a, Var<T> b) {
  return binary<T, Maximum>(a, b);
}

#define UKMD_INSTANTIATE(T)                      \
  template Var<T> neg(Var<T>);                   \
  template Var<T> exp(Var<T>);                   \
  template Var<T> log(Var<T>);                   \
  template Var<T> sqrt(Var<T>);                  \
  template Var<T> abs(Var<T>);                   \
  template Var<T> square(Var<T>);                \
  template Var<T> reciprocal(Var<T>);            \
  template Var<T> sin(Var<T>);                   \
  template Var<T> cos(Var<T>);                   \
  template Var<T> asin(Var<T>);                  \
  template Var<T> acos(Var<T>);                  \
  template Var<T> atan(Var<T>);                  \
  template Var<T> tanh(Var<T>);                  \
  template Var<T> sigmoid(Var<T>);               \
  template Var<T> relu(Var<T>);                  \
  template Var<T> leaky_relu(Var<T>, double);    \
  template Var<T> clamp(Var<T>, double, double); \
  template Var<T> add_scalar(Var<T>, double);    \
  template Var<T> mul_scalar(Var<T>, double);    \
  template Var<T> pow_scalar(Var<T>, double);    \
  template Var<T> add(Var<T>, Var<T>);           \
  template Var<T> sub(Var<T>, Var<T>);           \
  template Var<T> mul(Var<T>, Var<T>);           \
  template Var<T> div(Var<T>, Var<T>);           \
  template Var<T> atan2(Var<T>, Var<T>);         \
  template Var<T> minimum(Var<T>, Var<T>);       \
  template Var<T> maximum(Var<T>, Var<T>);
UKMD_INSTANTIATE(float)
UKMD_INSTANTIATE(double)
#undef UKMD_INSTANTIATE

}  // namespace ukmd::ad
