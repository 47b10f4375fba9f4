# ukmd-bench: every bench/*_benchmark.cpp in one Google Benchmark binary.
include(${PROJECT_SOURCE_DIR}/cmake/benchmark.cmake)
file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_benchmark.cpp)
add_executable(ukmd-bench ${srcs})
target_link_libraries(ukmd-bench PRIVATE ukmd::pipeline benchmark::benchmark_main ukmd_flags)
