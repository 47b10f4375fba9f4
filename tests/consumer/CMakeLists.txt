# A project outside ukmd that uses the installed package: find_package(ukmd CONFIG REQUIRED
# COMPONENTS autodiff) then ukmd::autodiff and ukmd::engine, with no compile flags of its own
# (in particular no -march, which the library is built with). Configured, built and run by
# the test suite (consumer/find_package).
cmake_minimum_required(VERSION 3.25)
project(ukmd_consumer LANGUAGES CXX)
find_package(ukmd CONFIG REQUIRED COMPONENTS autodiff)
# Only what autodiff builds on is loaded, and none of the pipeline's or Embree's packages.
if(NOT TARGET ukmd::engine OR TARGET ukmd::nn OR TARGET ukmd::pipeline)
  message(FATAL_ERROR "COMPONENTS autodiff loaded the wrong targets")
endif()
foreach(pkg nlohmann_json embree fmt nanoflann)
  if(${pkg}_FOUND)
    message(FATAL_ERROR "COMPONENTS autodiff looked for ${pkg}")
  endif()
endforeach()
# An unknown component is not found, and says so.
find_package(ukmd CONFIG QUIET COMPONENTS autodiff nosuch)
if(ukmd_FOUND)
  message(FATAL_ERROR "an unknown component was found")
endif()
# Everything, for the rest (loads the remaining components on top).
find_package(ukmd CONFIG REQUIRED)
if(NOT TARGET ukmd::pipeline)
  message(FATAL_ERROR "find_package(ukmd) without COMPONENTS did not load the pipeline")
endif()
add_executable(fit_circle fit_circle.cpp)
target_link_libraries(fit_circle PRIVATE ukmd::autodiff)
add_executable(register_box register_box.cpp)
target_link_libraries(register_box PRIVATE ukmd::autodiff ukmd::engine)
