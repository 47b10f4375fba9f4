// Private helpers shared by the reduce, linalg and shape ops: axis normalisation, the
// [outer, n, inner] view of a tensor around one axis, and shape-error messages in the style
// of broadcast_shapes ("[autodiff] <op>: ...").
#pragma once

#include <algorithm>
#include <cstdint>
#include <initializer_list>
#include <stdexcept>
#include <string>

#include "ukmd/autodiff/shape.h"
#include "ukmd/engine/parallel.h"

namespace ukmd::ad::detail {

[[noreturn]] inline void shape_error(const char* op, const std::string& what) {
  throw std::invalid_argument(std::string("[autodiff] ") + op + ": " + what);
}

// axis in [-rank, rank) -> [0, rank); throws naming the op and the shape otherwise.
inline int normalize_axis(const char* op, const Shape& s, int axis) {
  const int a = axis < 0 ? axis + s.rank : axis;
  if (a < 0 || a >= s.rank) shape_error(op, "axis " + std::to_string(axis) + " out of range for shape " + s.str());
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

namespace ukmd::ad::detail {

// s without its last `drop` dimensions (the leading shape of an op on trailing blocks).
inline Shape leading(const Shape& s, int drop) {
  Shape out;
  for (int i = 0; i + drop < s.rank; ++i) out.dims[out.rank++] = s.dims[i];
  return out;
}

// lead followed by tail; throws naming the op when the rank would exceed Shape::kMaxRank.
inline Shape with_tail(const char* op, const Shape& lead, std::initializer_list<int64_t> tail) {
  if (lead.rank + static_cast<int>(tail.size()) > Shape::kMaxRank)
    shape_error(op, "result of leading shape " + lead.str() + " plus " + std::to_string(tail.size()) +
                        " trailing dimensions exceeds rank 4");
  Shape out = lead;
  for (int64_t d : tail) out.dims[out.rank++] = d;
  return out;
}

// Broadcast of two leading shapes, NumPy-style, for ops acting on trailing blocks (a 3-vector,
// a 3x3 matrix). Output row r (row-major over `out`) reads row ra of a and rb of b.
// Errors name the op and the inputs' full shapes fa, fb.
struct RowBroadcast {
  Shape out;
  int64_t rows = 1;
  int64_t dims[4] = {1, 1, 1, 1};
  int64_t sa[4] = {0, 0, 0, 0}, sb[4] = {0, 0, 0, 0};
  bool a_full = true, b_full = true;  // input's leading shape equals out (row index = r)

  int64_t row_a(int64_t r) const { return a_full ? r : map(r, sa); }
  int64_t row_b(int64_t r) const { return b_full ? r : map(r, sb); }

 private:
  int64_t map(int64_t r, const int64_t* st) const {
    int64_t off = 0;
    for (int k = 3; k >= 0; --k) {
      off += (r % dims[k]) * st[k];
      r /= dims[k];
    }
    return off;
  }
};

inline RowBroadcast row_broadcast(const char* op, const Shape& la, const Shape& lb, const Shape& fa, const Shape& fb) {
  RowBroadcast m;
  m.out.rank = std::max(la.rank, lb.rank);
  int64_t stride_a = 1, stride_b = 1;
  for (int k = 0; k < m.out.rank; ++k) {  // k counts from the back
    const int64_t da = k < la.rank ? la.dims[la.rank - 1 - k] : 1;
    const int64_t db = k < lb.rank ? lb.dims[lb.rank - 1 - k] : 1;
    if (da != db && da != 1 && db != 1)
      shape_error(op, "shapes " + fa.str() + " and " + fb.str() + " do not broadcast");
    const int64_t d = da == 1 ? db : da;
    m.out.dims[m.out.rank - 1 - k] = d;
    m.dims[3 - k] = d;
    m.sa[3 - k] = da == 1 ? 0 : stride_a;
    m.sb[3 - k] = db == 1 ? 0 : stride_b;
    stride_a *= da;
    stride_b *= db;
  }
  m.rows = m.out.numel();
  m.a_full = la == m.out;
  m.b_full = lb == m.out;
  return m;
}

// f(r, ra, rb) for each output row of m; in parallel when every row has its own writer among
// the buffers f accumulates into (exclusive), serially otherwise. row_cost (work per row)
// sets how many rows make the fork worth it.
template <class F>
void for_rows(const RowBroadcast& m, bool exclusive, int64_t row_cost, F&& f) {
  constexpr int64_t kParallelWork = 1 << 15;
  const int64_t min_rows = std::max<int64_t>(1, kParallelWork / std::max<int64_t>(1, row_cost));
  if (exclusive)
    parallel_for(
        0, m.rows, [&](int64_t r) { f(r, m.row_a(r), m.row_b(r)); }, min_rows);
  else
    for (int64_t r = 0; r < m.rows; ++r) f(r, m.row_a(r), m.row_b(r));
}

}  // namespace ukmd::ad::detail

namespace ukmd::ad::detail {

// A strided walk over an input seen through an output of rank <= 4 (padded with leading 1s):
// od are the output dims, st the input stride along each output axis (0 where it stretches).
// Transpose and expand are both such views.
struct StridedView {
  int64_t od[4];
  int64_t st[4];
};

// f(i_out, i_in) for every output element, in output order.
template <class F>
void for_each_strided(const StridedView& v, F&& f) {
  int64_t i = 0;
  for (int64_t i0 = 0; i0 < v.od[0]; ++i0)
    for (int64_t i1 = 0; i1 < v.od[1]; ++i1)
      for (int64_t i2 = 0; i2 < v.od[2]; ++i2) {
        const int64_t base = i0 * v.st[0] + i1 * v.st[1] + i2 * v.st[2];
        for (int64_t i3 = 0; i3 < v.od[3]; ++i3, ++i) f(i, base + i3 * v.st[3]);
      }
}

}  // namespace ukmd::ad::detail
