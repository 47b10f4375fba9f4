// Private helpers shared by the reduce, linalg and shape ops: axis normalisation, the
// [outer, n, inner] view of a tensor around one axis, and shape-error messages in the style
// of broadcast_shapes ("[autodiff] <op>: ...").
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

#include "ukmd/autodiff/shape.h"

namespace ukmd::ad::detail {

[[noreturn]] inline void shape_error(const char* op, const std::string& what) {
  throw std::invalid_argument(std::string("[autodiff] ") + op + ": " + what);
}

// axis in [-rank, rank) -> [0, rank); throws naming the op and the shape otherwise.
inline int normalize_axis(const char* op, const Shape& s, int axis) {
  const int a = axis < 0 ? axis + s.rank : axis;
  if (a < 0 || a >= s.rank)
    shape_error(op, "axis " + std::to_string(axis) + " out of range for shape " + s.str());
  return a;
}

// x viewed as [outer, n, inner] around axis a.
struct AxisView {
  int64_t outer = 1, n = 1, inner = 1;
};

inline AxisView axis_view(const Shape& s, int a) {
  AxisView v;
  for (int i = 0; i < a; ++i) v.outer *= s.dims[i];
  v.n = s.dims[a];
  for (int i = a + 1; i < s.rank; ++i) v.inner *= s.dims[i];
  return v;
}

// s without dimension a (keepdim false) or with it set to 1 (keepdim true).
inline Shape reduced_shape(const Shape& s, int a, bool keepdim) {
  Shape out;
  for (int i = 0; i < s.rank; ++i) {
    if (i == a && !keepdim) continue;
    out.dims[out.rank++] = i == a ? 1 : s.dims[i];
  }
  return out;
}

}  // namespace ukmd::ad::detail
