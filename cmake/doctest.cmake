# doctest (Debian: doctest-dev). Unit tests, registered with CTest per test case.
if(TARGET doctest::doctest)
  return()
endif()
find_package(doctest REQUIRED)
include(${doctest_DIR}/doctest.cmake)
