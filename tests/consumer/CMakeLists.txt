# A project outside ukmd that uses the installed package: find_package(ukmd CONFIG REQUIRED)
# then ukmd::autodiff and ukmd::engine, with no compile flags of its own (in particular no
# -march, which the library is built with). Configured, built and run by the test suite
# (consumer/find_package).
cmake_minimum_required(VERSION 3.25)
project(ukmd_consumer LANGUAGES CXX)
find_package(ukmd CONFIG REQUIRED)
add_executable(fit_circle fit_circle.cpp)
target_link_libraries(fit_circle PRIVATE ukmd::autodiff)
add_executable(register_box register_box.cpp)
target_link_libraries(register_box PRIVATE ukmd::autodiff ukmd::engine)
