#include "ukmd/engine/parallel.h"

#include <omp.h>

#include <stdexcept>
#include <string>

namespace ukmd {

int num_threads() { return omp_get_max_threads(); }

void set_num_threads(int n) {
  if (n < 0 || n > kMaxThreads)
    throw std::invalid_argument("threads must be in [0, " + std::to_string(kMaxThreads) + "] (0: all cores), got " +
                                std::to_string(n));
  if (n == 0) n = omp_get_num_procs();
  omp_set_num_threads(n);
}

int thread_index() { return omp_get_thread_num(); }

}  // namespace ukmd
