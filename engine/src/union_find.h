// Union-find over [0, n) with path halving; the smaller index becomes a root, so each set's
// root is its smallest member (deterministic labels). Private to the engine's sources.
#pragma once

#include <cstdint>
#include <numeric>
#include <utility>
#include <vector>

namespace ukmd::detail {

struct UnionFind {
  std::vector<int32_t> parent;
  explicit UnionFind(int32_t n) : parent(static_cast<size_t>(n)) { std::iota(parent.begin(), parent.end(), 0); }
  int32_t find(int32_t i) {
    while (parent[static_cast<size_t>(i)] != i) {
      parent[static_cast<size_t>(i)] = parent[static_cast<size_t>(parent[static_cast<size_t>(i)])];  // halving
      i = parent[static_cast<size_t>(i)];
    }
    return i;
  }
  void unite(int32_t a, int32_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) std::swap(a, b);
    parent[static_cast<size_t>(a)] = b;  // the smaller index becomes the root
  }
};

}  // namespace ukmd::detail
