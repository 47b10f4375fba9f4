// Elementwise ops. Unary ops keep the shape; binary ops broadcast NumPy-style (shapes
// right-aligned, a dimension of 1 or a missing leading one stretches), and the backward of a
// broadcast input sums the gradient over the stretched dimensions.
// Kinks follow PyTorch: d|x|/dx = 0 at 0, relu'(0) = 0, clamp passes the gradient on
// [lo, hi] inclusive, minimum/maximum give a tie to the first argument.
#pragma once

#include "ukmd/autodiff/tape.h"

namespace ukmd::ad {

template <class T>
Var<T> neg(Var<T> x);
template <class T>
Var<T> exp(Var<T> x);
template <class T>
Var<T> log(Var<T> x);
template <class T>
Var<T> sqrt(Var<T> x);
template <class T>
Var<T> abs(Var<T> x);
template <class T>
Var<T> square(Var<T> x);
template <class T>
Var<T> reciprocal(Var<T> x);
template <class T>
Var<T> sin(Var<T> x);
template <class T>
Var<T> cos(Var<T> x);
template <class T>
Var<T> asin(Var<T> x);  // |x| < 1 for a finite gradient
template <class T>
Var<T> acos(Var<T> x);  // |x| < 1 for a finite gradient
template <class T>
Var<T> atan(Var<T> x);
template <class T>
Var<T> tanh(Var<T> x);
template <class T>
Var<T> sigmoid(Var<T> x);
template <class T>
Var<T> relu(Var<T> x);
template <class T>
Var<T> leaky_relu(Var<T> x, double slope);
template <class T>
Var<T> clamp(Var<T> x, double lo, double hi);
template <class T>
Var<T> add_scalar(Var<T> x, double s);
template <class T>
Var<T> mul_scalar(Var<T> x, double s);
template <class T>
Var<T> pow_scalar(Var<T> x, double e);  // x^e, x > 0 unless e is an integer

template <class T>
Var<T> add(Var<T> a, Var<T> b);
template <class T>
Var<T> sub(Var<T> a, Var<T> b);
template <class T>
Var<T> mul(Var<T> a, Var<T> b);
template <class T>
Var<T> div(Var<T> a, Var<T> b);
template <class T>
Var<T> atan2(Var<T> a, Var<T> b);  // the angle of (b, a), as std::atan2(a, b)
template <class T>
Var<T> minimum(Var<T> a, Var<T> b);
template <class T>
Var<T> maximum(Var<T> a, Var<T> b);

template <class T>
inline Var<T> operator+(Var<T> a, Var<T> b) {
  return add(a, b);
}
template <class T>
inline Var<T> operator-(Var<T> a, Var<T> b) {
  return sub(a, b);
}
template <class T>
inline Var<T> operator*(Var<T> a, Var<T> b) {
  return mul(a, b);
}
template <class T>
inline Var<T> operator/(Var<T> a, Var<T> b) {
  return div(a, b);
}
template <class T>
inline Var<T> operator-(Var<T> a) {
  return neg(a);
}
// A scalar operand is any arithmetic value (x * 2.0 and x + 1 on a float tape): it is taken as
// a double, as add_scalar and mul_scalar compute.
template <class T>
inline Var<T> operator+(Var<T> a, double s) {
  return add_scalar(a, s);
}
template <class T>
inline Var<T> operator+(double s, Var<T> a) {
  return add_scalar(a, s);
}
template <class T>
inline Var<T> operator-(Var<T> a, double s) {
  return add_scalar(a, -s);
}
template <class T>
inline Var<T> operator-(double s, Var<T> a) {
  return add_scalar(neg(a), s);
}
template <class T>
inline Var<T> operator*(Var<T> a, double s) {
  return mul_scalar(a, s);
}
template <class T>
inline Var<T> operator*(double s, Var<T> a) {
  return mul_scalar(a, s);
}
template <class T>
inline Var<T> operator/(Var<T> a, double s) {
  return mul_scalar(a, 1.0 / s);
}
template <class T>
inline Var<T> operator/(double s, Var<T> a) {
  return mul_scalar(reciprocal(a), s);
}

}  // namespace ukmd::ad
