# Google Benchmark (Debian: libbenchmark-dev). Kernel throughput in ukmd-bench.
if(TARGET benchmark::benchmark)
  return()
endif()
find_package(benchmark REQUIRED)
