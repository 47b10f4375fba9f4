# ukmd: a differentiable geometry engine and unsupervised kinematic motion detection.
# One library per top-level folder; dependencies run one way:
#   engine -> autodiff -> nn -> pipeline -> tools
cmake_minimum_required(VERSION 3.25)
project(ukmd VERSION 0.1.0 LANGUAGES C CXX)

option(UKMD_NATIVE "Compile for this machine's SIMD (-march=native)" ON)
option(UKMD_BUILD_TESTS "Build the doctest suites" ON)
option(UKMD_BUILD_BENCH "Build ukmd-bench (Google Benchmark)" ON)
option(UKMD_BUILD_TOOLS "Build the command-line tools" ON)
option(UKMD_WERROR "Treat warnings as errors" OFF)
option(UKMD_SANITIZE_ADDRESS "Build with AddressSanitizer and UBSan" OFF)
option(UKMD_FUZZ "Build the libFuzzer targets in tests/fuzz (clang)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)
include(cmake/Eigen3.cmake)
include(cmake/OpenMP.cmake)
include(cmake/Embree.cmake)
include(cmake/nanoflann.cmake)
include(cmake/fmt.cmake)
include(cmake/nlohmann_json.cmake)
include(cmake/stb.cmake)

# Compile flags shared by every ukmd target (not exported to consumers).
add_library(ukmd_flags INTERFACE)
target_compile_options(ukmd_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow
  -Wno-unknown-pragmas $<$<BOOL:${UKMD_WERROR}>:-Werror>
  # GCC 12 reports impossible memcpy overlaps inside std::string concatenation at -O3
  # (GCC bug 105329); the warning is noise there.
  $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>
  # No errno from sqrt and friends: nothing reads it, and setting it keeps loops such as the
  # Adam update from vectorising. Results are unchanged (invalid input still gives NaN).
  -fno-math-errno)
# Eigen's own OpenMP split of a large product sizes its blocks by the thread count, so the
# order of each sum, and its last bits, followed --threads (the encoder's training did). Our
# kernels split the work themselves, in a fixed way.
target_compile_definitions(ukmd_flags INTERFACE EIGEN_DONT_PARALLELIZE)
if(UKMD_NATIVE)
  target_compile_options(ukmd_flags INTERFACE -march=native)
endif()
if(UKMD_SANITIZE_ADDRESS)
  target_compile_options(ukmd_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(ukmd_flags INTERFACE -fsanitize=address,undefined)
endif()
if(UKMD_FUZZ)
  include(cmake/libFuzzer.cmake)
endif()

# ukmd_library(<name> DEPS <targets...>): sources in <name>/src, public headers in
# <name>/include/ukmd/<name>; exported as ukmd::<name>.
function(ukmd_library name)
  cmake_parse_arguments(ARG "" "PC_REQUIRES;PC_LIBS" "DEPS;PRIVATE_DEPS;EXTRA_EXPORTS" ${ARGN})
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/src/*.cpp)
  if(srcs)
    add_library(ukmd_${name} STATIC ${srcs})
    set(scope PUBLIC)
    target_link_libraries(ukmd_${name} PRIVATE ukmd_flags ${ARG_PRIVATE_DEPS})
  else()  # a layer with no sources would be headers only
    add_library(ukmd_${name} INTERFACE)
    set(scope INTERFACE)
  endif()
  add_library(ukmd::${name} ALIAS ukmd_${name})
  set_target_properties(ukmd_${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME ukmd_${name})
  target_include_directories(ukmd_${name} ${scope}
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/${name}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(ukmd_${name} ${scope} ${ARG_DEPS})
  target_compile_features(ukmd_${name} ${scope} cxx_std_20)
  # Eigen's alignment is part of the ABI: by default it follows -march (64 bytes with AVX-512,
  # 16 without), so a consumer built with its own flags would free the library's matrices
  # with another allocator layout (heap corruption). Fixed here for the library and everyone
  # who links it: 64-byte heap alignment, 16-byte (SSE2, the x86-64 baseline) for fixed-size
  # members, whatever the flags.
  target_compile_definitions(ukmd_${name} ${scope} EIGEN_MAX_ALIGN_BYTES=64 EIGEN_MAX_STATIC_ALIGN_BYTES=16)
  # One export set per component, so find_package(ukmd COMPONENTS <c>) loads only what <c> needs.
  install(TARGETS ukmd_${name} ${ARG_EXTRA_EXPORTS} EXPORT ukmd_${name}Targets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT ukmd_${name}Targets NAMESPACE ukmd:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ukmd)
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/${name}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  # pkg-config: ukmd-<name>.pc, relocatable (paths relative to the file's own folder).
  set(PC_NAME ${name})
  file(RELATIVE_PATH PC_UP "/r/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/r")
  set(PC_REQUIRES ${ARG_PC_REQUIRES})
  set(PC_LIBS ${ARG_PC_LIBS})
  configure_file(${PROJECT_SOURCE_DIR}/cmake/ukmd.pc.in ${CMAKE_CURRENT_BINARY_DIR}/ukmd-${name}.pc @ONLY)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ukmd-${name}.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
endfunction()

# What a consumer needs is what the public headers use (Eigen, OpenMP's pragmas in parallel.h,
# nlohmann_json in the pipeline's) plus, the libraries being static, the link of what the
# sources use: Embree and fmt as plain -l names (no find_package of them for a consumer),
# nanoflann and stb (header-only, used in sources) not at all.
# stb_image_write is compiled into render.cpp only: a build-time include path, not exported.
set(UKMD_PC_SANITIZE "")
if(UKMD_SANITIZE_ADDRESS)
  set(UKMD_PC_SANITIZE "-fsanitize=address,undefined")
endif()
ukmd_library(engine DEPS Eigen3::Eigen OpenMP::OpenMP_CXX
  PRIVATE_DEPS $<BUILD_INTERFACE:ukmd_stb> $<BUILD_INTERFACE:nanoflann::nanoflann>
    $<BUILD_INTERFACE:embree> $<INSTALL_INTERFACE:embree3>
  EXTRA_EXPORTS ukmd_flags
  PC_REQUIRES "eigen3" PC_LIBS "-lembree3 -fopenmp ${UKMD_PC_SANITIZE}")
ukmd_library(autodiff DEPS ukmd::engine PC_REQUIRES "ukmd-engine")
ukmd_library(nn DEPS ukmd::autodiff PC_REQUIRES "ukmd-autodiff")
ukmd_library(pipeline DEPS ukmd::nn nlohmann_json::nlohmann_json
  PRIVATE_DEPS $<BUILD_INTERFACE:fmt::fmt> $<INSTALL_INTERFACE:fmt>
  PC_REQUIRES "ukmd-nn nlohmann_json" PC_LIBS "-lfmt")
if(UKMD_FUZZ)
  # Coverage guides the fuzzers (tests/fuzz) through the readers they drive; only those
  # sources carry it, so the rest of the suite runs at sanitizer speed, not coverage speed.
  set_source_files_properties(engine/src/mesh.cpp nn/src/state_io.cpp pipeline/src/load/mobility.cpp
    pipeline/src/run/checkpoint.cpp pipeline/src/output/shape_result.cpp pipeline/src/run/run_config.cpp
    PROPERTIES COMPILE_OPTIONS -fsanitize=fuzzer-no-link)
endif()
# ukmd.pc: the whole engine (every component).
configure_file(cmake/ukmd-all.pc.in ${CMAKE_CURRENT_BINARY_DIR}/ukmd.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ukmd.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/ukmdConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/ukmdConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ukmd)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/ukmdConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ukmdConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/ukmdConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ukmd)

if(UKMD_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(UKMD_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(UKMD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
