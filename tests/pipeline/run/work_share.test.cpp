// WorkShare: each rank's range of items, and the single-process defaults.
#include <doctest/doctest.h>

#include "ukmd/pipeline/run/work_share.h"

using ukmd::pipeline::WorkShare;

TEST_CASE("WorkShare::range: contiguous shares that cover every item once, sizes within one") {
  for (int size = 1; size <= 6; ++size)
    for (int64_t n : {0, 1, 5, 16, 17, 1000}) {
      CAPTURE(size);
      CAPTURE(n);
      int64_t next = 0, lo = n, hi = 0;
      for (int rank = 0; rank < size; ++rank) {
        const auto [b, e] = WorkShare{rank, size, {}}.range(n);
        CHECK(b == next);
        CHECK(e >= b);
        lo = std::min(lo, e - b), hi = std::max(hi, e - b);
        next = e;
      }
      CHECK(next == n);
      CHECK(hi - lo <= 1);
    }
}

TEST_CASE("WorkShare: one process gathers its own bytes, and its barrier returns") {
  const WorkShare one;
  CHECK(one.root());
  CHECK(one.gather("abc") == std::vector<std::string>{"abc"});
  one.barrier();
  int calls = 0;
  WorkShare two{1, 2, [&](std::string_view mine) {
                  ++calls;
                  return std::vector<std::string>{"x", std::string(mine)};
                }};
  CHECK_FALSE(two.root());
  CHECK(two.gather("y") == std::vector<std::string>{"x", "y"});
  two.barrier();
  CHECK(calls == 2);
}
