// Shape: the dimensions of a tensor, row-major, rank 0 (a scalar) to 4, e.g. [n], [n,3],
// [b,n,c]. Broadcasting follows NumPy: shapes are right-aligned and a dimension of 1 (or a
// missing leading one) stretches to the other's size.
#pragma once

#include <array>
#include <cstdint>
#include <initializer_list>
#include <ostream>
#include <string>

namespace ukmd::ad {

struct Shape {
  static constexpr int kMaxRank = 4;
  std::array<int64_t, kMaxRank> dims{};
  int rank = 0;

  Shape() = default;
  Shape(std::initializer_list<int64_t> d);

  // Dimension i; negative i counts from the back (-1 is the last).
  int64_t operator[](int i) const { return dims[i < 0 ? rank + i : i]; }
  int64_t numel() const {
    int64_t n = 1;
    for (int i = 0; i < rank; ++i) n *= dims[i];
    return n;
  }
  bool operator==(const Shape& o) const;
  bool operator!=(const Shape& o) const { return !(*this == o); }
  std::string str() const;  // "[2,3]"; "[]" for a scalar
};

inline std::ostream& operator<<(std::ostream& o, const Shape& s) { return o << s.str(); }

// The broadcast of a and b; throws naming `op` and both shapes when they are incompatible.
Shape broadcast_shapes(const Shape& a, const Shape& b, const char* op);

}  // namespace ukmd::ad
