// Forward-mode dual numbers for the small parameter chains of the motion loss (internal).
// The per-pair transform chain maps 26 scalars (axis, pivot, value, alignment, deformers) to
// a few affine maps; carrying all 26 partial derivatives forward costs a few microseconds per
// pair and epoch and lets the point loops (the real work) stay plain arithmetic: they produce
// dL/d(affine entries), which dot with the carried partials give dL/d(parameters).
#pragma once

#include <array>
#include <cmath>

namespace ukmd::pipeline::detail {

template <class T, int N>
struct Dual {
  T v{0};
  std::array<T, N> d{};

  Dual() = default;
  Dual(T value) : v(value) {}  // NOLINT: constants convert implicitly
  static Dual seed(T value, int k) {
    Dual r(value);
    r.d[k] = T(1);
    return r;
  }
};

#define UKMD_DUAL_T template <class T, int N>
UKMD_DUAL_T inline Dual<T, N> operator+(const Dual<T, N>& a, const Dual<T, N>& b) {
  Dual<T, N> r(a.v + b.v);
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] + b.d[k];
  return r;
}
UKMD_DUAL_T inline Dual<T, N> operator-(const Dual<T, N>& a, const Dual<T, N>& b) {
  Dual<T, N> r(a.v - b.v);
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] - b.d[k];
  return r;
}
UKMD_DUAL_T inline Dual<T, N> operator-(const Dual<T, N>& a) {
  Dual<T, N> r(-a.v);
  for (int k = 0; k < N; ++k) r.d[k] = -a.d[k];
  return r;
}
// d(ab) = a db + b da
UKMD_DUAL_T inline Dual<T, N> operator*(const Dual<T, N>& a, const Dual<T, N>& b) {
  Dual<T, N> r(a.v * b.v);
  for (int k = 0; k < N; ++k) r.d[k] = a.v * b.d[k] + b.v * a.d[k];
  return r;
}
UKMD_DUAL_T inline Dual<T, N> operator*(const Dual<T, N>& a, T s) {
  Dual<T, N> r(a.v * s);
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] * s;
  return r;
}
UKMD_DUAL_T inline Dual<T, N> operator*(T s, const Dual<T, N>& a) { return a * s; }
UKMD_DUAL_T inline Dual<T, N> operator+(const Dual<T, N>& a, T s) {
  Dual<T, N> r = a;
  r.v += s;
  return r;
}
UKMD_DUAL_T inline Dual<T, N> operator-(T s, const Dual<T, N>& a) { return -a + s; }
// d(a/b) = (da - (a/b) db) / b
UKMD_DUAL_T inline Dual<T, N> operator/(const Dual<T, N>& a, const Dual<T, N>& b) {
  const T q = a.v / b.v, ib = T(1) / b.v;
  Dual<T, N> r(q);
  for (int k = 0; k < N; ++k) r.d[k] = (a.d[k] - q * b.d[k]) * ib;
  return r;
}
// chain rule for unary f: d f(a) = f'(a) da
UKMD_DUAL_T inline Dual<T, N> chain(const Dual<T, N>& a, T f, T df) {
  Dual<T, N> r(f);
  for (int k = 0; k < N; ++k) r.d[k] = df * a.d[k];
  return r;
}
UKMD_DUAL_T inline Dual<T, N> sqrt(const Dual<T, N>& a) {  // d sqrt a = da / (2 sqrt a)
  const T s = std::sqrt(a.v);
  return chain(a, s, s > 0 ? T(0.5) / s : T(0));
}
UKMD_DUAL_T inline Dual<T, N> sin(const Dual<T, N>& a) { return chain(a, std::sin(a.v), std::cos(a.v)); }
UKMD_DUAL_T inline Dual<T, N> cos(const Dual<T, N>& a) { return chain(a, std::cos(a.v), -std::sin(a.v)); }
// torch.clamp: gradient 1 on the closed interval, 0 outside
UKMD_DUAL_T inline Dual<T, N> clamp(const Dual<T, N>& a, T lo, T hi) {
  if (a.v < lo) return Dual<T, N>(lo);
  if (a.v > hi) return Dual<T, N>(hi);
  return a;
}
// |a| with d|a| = sign(a), sign(0) = 0 (G16)
UKMD_DUAL_T inline Dual<T, N> abs(const Dual<T, N>& a) {
  return chain(a, std::abs(a.v), a.v > 0 ? T(1) : (a.v < 0 ? T(-1) : T(0)));
}
UKMD_DUAL_T inline Dual<T, N> relu(const Dual<T, N>& a) { return a.v > 0 ? a : Dual<T, N>(T(0)); }
#undef UKMD_DUAL_T

// Small fixed-size vectors and matrices over any scalar (T or Dual), row-major.
template <class S>
struct V3 {
  S x[3];
  S& operator[](int i) { return x[i]; }
  const S& operator[](int i) const { return x[i]; }
};
template <class S>
struct M3 {
  S m[3][3];
  S& operator()(int r, int c) { return m[r][c]; }
  const S& operator()(int r, int c) const { return m[r][c]; }
};

template <class S>
inline M3<S> identity() {
  M3<S> r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = S(i == j ? 1.0 : 0.0);
  return r;
}
template <class S>
inline M3<S> matmul(const M3<S>& a, const M3<S>& b) {
  M3<S> r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = a(i, 0) * b(0, j) + a(i, 1) * b(1, j) + a(i, 2) * b(2, j);
  return r;
}
template <class S>
inline M3<S> transpose(const M3<S>& a) {
  M3<S> r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = a(j, i);
  return r;
}
template <class S>
inline V3<S> matvec(const M3<S>& a, const V3<S>& v) {
  V3<S> r;
  for (int i = 0; i < 3; ++i) r[i] = a(i, 0) * v[0] + a(i, 1) * v[1] + a(i, 2) * v[2];
  return r;
}
template <class S>
inline V3<S> add(const V3<S>& a, const V3<S>& b) {
  return {{a[0] + b[0], a[1] + b[1], a[2] + b[2]}};
}
template <class S>
inline V3<S> sub(const V3<S>& a, const V3<S>& b) {
  return {{a[0] - b[0], a[1] - b[1], a[2] - b[2]}};
}
template <class S>
inline S dot(const V3<S>& a, const V3<S>& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
template <class S, class F>
inline V3<S> scale(const V3<S>& a, const F& s) {
  return {{a[0] * s, a[1] * s, a[2] * s}};
}

// Rodrigues: R = cos q I + sin q [u]x + (1 - cos q) u u^T, u a unit vector.
template <class S>
inline M3<S> rodrigues(const V3<S>& u, const S& q) {
  using std::cos, std::sin;
  const S c = cos(q), s = sin(q);
  const S t = S(1.0) - c;
  M3<S> r;
  r(0, 0) = c + t * u[0] * u[0];
  r(0, 1) = t * u[0] * u[1] - s * u[2];
  r(0, 2) = t * u[0] * u[2] + s * u[1];
  r(1, 0) = t * u[1] * u[0] + s * u[2];
  r(1, 1) = c + t * u[1] * u[1];
  r(1, 2) = t * u[1] * u[2] - s * u[0];
  r(2, 0) = t * u[2] * u[0] - s * u[1];
  r(2, 1) = t * u[2] * u[1] + s * u[0];
  r(2, 2) = c + t * u[2] * u[2];
  return r;
}

// Rotation about world +Y by phi: x' = cos x + sin z, z' = -sin x + cos z.
template <class S>
inline M3<S> rot_y(const S& phi) {
  using std::cos, std::sin;
  const S c = cos(phi), s = sin(phi);
  M3<S> r;
  r(0, 0) = c, r(0, 1) = S(0.0), r(0, 2) = s;
  r(1, 0) = S(0.0), r(1, 1) = S(1.0), r(1, 2) = S(0.0);
  r(2, 0) = -s, r(2, 1) = S(0.0), r(2, 2) = c;
  return r;
}

}  // namespace ukmd::pipeline::detail
