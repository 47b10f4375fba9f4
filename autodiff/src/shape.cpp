#include "ukmd/autodiff/shape.h"

#include <algorithm>
#include <stdexcept>

namespace ukmd::ad {

Shape::Shape(std::initializer_list<int64_t> d) {
  if (d.size() > static_cast<size_t>(kMaxRank))
    throw std::invalid_argument("[autodiff] shape of rank " + std::to_string(d.size()) + " exceeds the maximum rank 4");
  for (int64_t v : d) {
    if (v < 0) throw std::invalid_argument("[autodiff] negative dimension in shape");
    dims[rank++] = v;
  }
}

bool Shape::operator==(const Shape& o) const {
  if (rank != o.rank) return false;
  for (int i = 0; i < rank; ++i)
    if (dims[i] != o.dims[i]) return false;
  return true;
}

std::string Shape::str() const {
  std::string s = "[";
  for (int i = 0; i < rank; ++i) s += (i ? "," : "") + std::to_string(dims[i]);
  return s + "]";
}

Shape broadcast_shapes(const Shape& a, const Shape& b, const char* op) {
  Shape out;
  out.rank = std::max(a.rank, b.rank);
  for (int k = 0; k < out.rank; ++k) {  // k counts from the back
    const int64_t da = k < a.rank ? a.dims[a.rank - 1 - k] : 1;
    const int64_t db = k < b.rank ? b.dims[b.rank - 1 - k] : 1;
    if (da != db && da != 1 && db != 1)
      throw std::invalid_argument(std::string("[autodiff] ") + op + ": shapes " + a.str() + " and " + b.str() +
                                  " do not broadcast");
    out.dims[out.rank - 1 - k] = da == 1 ? db : da;
  }
  return out;
}

}  // namespace ukmd::ad
