# Installs the ukmd build at UKMD_BINARY_DIR into WORK_DIR/prefix, then configures, builds
# and runs the consumer project against it. Fails on the first step that fails.
file(REMOVE_RECURSE ${WORK_DIR})
function(step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    string(REPLACE ";" " " cmd "${ARGN}")
    message(FATAL_ERROR "consumer step failed (${rc}): ${cmd}")
  endif()
endfunction()
step(${CMAKE_COMMAND} --install ${UKMD_BINARY_DIR} --prefix ${WORK_DIR}/prefix)
step(${CMAKE_COMMAND} -S ${CONSUMER_SOURCE_DIR} -B ${WORK_DIR}/build -G ${CMAKE_GENERATOR}
  -DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix -DCMAKE_BUILD_TYPE=Release
  -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER})  # the library's compiler (one sanitizer runtime)
step(${CMAKE_COMMAND} --build ${WORK_DIR}/build)
step(${WORK_DIR}/build/fit_circle)
step(${WORK_DIR}/build/register_box)
# The same fit through pkg-config and a plain Makefile; ukmd.pc (everything) resolves too.
set(pc_path ${WORK_DIR}/prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig)
step(${CMAKE_COMMAND} -E env PKG_CONFIG_PATH=${pc_path} pkg-config --exists --print-errors ukmd)
step(${CMAKE_COMMAND} -E env PKG_CONFIG_PATH=${pc_path} make -s -f ${CONSUMER_SOURCE_DIR}/Makefile
  SRC=${CONSUMER_SOURCE_DIR} OUT=${WORK_DIR} CXX=${CMAKE_CXX_COMPILER})
step(${WORK_DIR}/fit_circle_pc)
