// WorkShare: how one run's independent work items are split among cooperating processes.
// The pipeline knows no transport: a launcher (tools/ukmd-run with MPI) gives each process its
// rank and an all-gather; the default is one process doing everything.
//
// Within a stage the items are the ordered joint pairs of the grouping and the joints of a
// motion stage (fit and validation). Every item has the same expected work within a stage
// (run_step_work counts the same pair-epochs for each), so a rank's share is a contiguous run
// of items whose count differs from the others' by at most one. Each item's result depends only
// on its inputs and seeded streams, never on which process computed it, so the gathered
// results, and everything written, are the same bits for any number of processes.
#pragma once

#include <algorithm>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace ukmd::pipeline {

struct WorkShare {
  int rank = 0, size = 1;
  // Every rank's bytes in rank order, returned on every rank. Called collectively: by all ranks,
  // in the same order. Unset means a single process.
  std::function<std::vector<std::string>(std::string_view mine)> allgather;

  bool root() const { return rank == 0; }
  // [begin, end) of items 0 .. n-1 for this rank: contiguous, sizes differ by at most one.
  std::pair<int64_t, int64_t> range(int64_t n) const {
    const int64_t q = n / size, r = n % size;
    const int64_t b = rank * q + std::min<int64_t>(rank, r);
    return {b, b + q + (rank < r ? 1 : 0)};
  }
  // All ranks' bytes (size 1: just `mine`).
  std::vector<std::string> gather(std::string_view mine) const {
    if (size == 1 || !allgather) return {std::string(mine)};
    return allgather(mine);
  }
  // Returns once every rank has called it.
  void barrier() const {
    if (size > 1 && allgather) allgather({});
  }
};

}  // namespace ukmd::pipeline
