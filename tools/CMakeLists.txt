# Executables: every tools/ukmd-*.cpp becomes the command of the same name.
include(${PROJECT_SOURCE_DIR}/cmake/CLI11.cmake)
file(GLOB tool_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ukmd-*.cpp)
foreach(src ${tool_srcs})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ukmd::pipeline CLI11::CLI11 ukmd_flags)
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endforeach()
