# Test suites mirror the source tree: tests/<area>/<path>.test.cpp tests <area>/src/<path>.cpp.
# One doctest executable per area, each test case registered with CTest.
include(${PROJECT_SOURCE_DIR}/cmake/doctest.cmake)

set(UKMD_TEST_DATA "${PROJECT_SOURCE_DIR}/../shared/data/partnet-mobility" CACHE PATH
  "PartNet-Mobility objects for the tests that use real data (skipped when absent)")

function(ukmd_test_suite area)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*.test.cpp)
  if(NOT srcs)
    return()
  endif()
  add_executable(ukmd_${area}_tests main.cpp ${srcs})
  target_include_directories(ukmd_${area}_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(ukmd_${area}_tests PRIVATE ${ARG_DEPS} doctest::doctest ukmd_flags)
  target_compile_definitions(ukmd_${area}_tests PRIVATE
    UKMD_TEST_DATA="${UKMD_TEST_DATA}" UKMD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    UKMD_BINARY_DIR="${PROJECT_BINARY_DIR}")
  doctest_discover_tests(ukmd_${area}_tests TEST_PREFIX "${area}/")
endfunction()

ukmd_test_suite(engine DEPS ukmd::engine)
ukmd_test_suite(autodiff DEPS ukmd::autodiff)
ukmd_test_suite(nn DEPS ukmd::nn)
ukmd_test_suite(pipeline DEPS ukmd::pipeline)
ukmd_test_suite(tools DEPS ukmd::pipeline)
include(${PROJECT_SOURCE_DIR}/cmake/mpi.cmake)
if(TARGET MPI::MPI_CXX AND MPIEXEC_EXECUTABLE)
  # the MPI run of ukmd-run (tests/tools/ukmd-run.test.cpp) through this mpirun
  target_compile_definitions(ukmd_tools_tests PRIVATE UKMD_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()

# The consumer project: install this build into a scratch prefix, then configure, build and
# run tests/consumer against it with find_package(ukmd CONFIG REQUIRED COMPONENTS ...), and
# build and run one of its programs again through pkg-config and a plain Makefile.
add_test(NAME consumer/find_package
  COMMAND ${CMAKE_COMMAND}
    -DUKMD_BINARY_DIR=${PROJECT_BINARY_DIR}
    -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer-work
    -DCMAKE_GENERATOR=${CMAKE_GENERATOR} -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
    -DCMAKE_INSTALL_LIBDIR=${CMAKE_INSTALL_LIBDIR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
set_tests_properties(consumer/find_package PROPERTIES TIMEOUT 600)

# No global state: the libraries define no writable global data.
add_test(NAME build/no_mutable_globals
  COMMAND ${CMAKE_COMMAND} -DUKMD_BINARY_DIR=${PROJECT_BINARY_DIR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/check_globals.cmake)

# Test names CTest can run (tests/check_test_names.cmake).
add_test(NAME build/test_names_reach_ctest
  COMMAND ${CMAKE_COMMAND} -DTESTS_DIR=${CMAKE_CURRENT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/check_test_names.cmake)

# The tree follows .clang-format (tests/check_format.cmake); skipped, saying so, without
# clang-format-14 (tools/ukmd.sh installs it).
find_program(UKMD_CLANG_FORMAT NAMES clang-format-14)
if(UKMD_CLANG_FORMAT)
  add_test(NAME build/clang_format
    COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DCLANG_FORMAT=${UKMD_CLANG_FORMAT}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/check_format.cmake)
else()
  add_test(NAME build/clang_format COMMAND ${CMAKE_COMMAND} -E echo "skipped: clang-format-14 not found")
endif()

if(UKMD_FUZZ)
  add_subdirectory(fuzz)
endif()
