# The tree follows .clang-format: every C++ file of the source folders formats to itself
# (clang-format --dry-run --Werror). Run `clang-format-14 -i` on a file this names to fix it.
file(GLOB_RECURSE srcs
  "${SOURCE_DIR}/engine/*.cpp" "${SOURCE_DIR}/engine/*.h" "${SOURCE_DIR}/autodiff/*.cpp" "${SOURCE_DIR}/autodiff/*.h"
  "${SOURCE_DIR}/nn/*.cpp" "${SOURCE_DIR}/nn/*.h" "${SOURCE_DIR}/pipeline/*.cpp" "${SOURCE_DIR}/pipeline/*.h"
  "${SOURCE_DIR}/tools/*.cpp" "${SOURCE_DIR}/tools/*.h" "${SOURCE_DIR}/bench/*.cpp" "${SOURCE_DIR}/bench/*.h"
  "${SOURCE_DIR}/tests/*.cpp" "${SOURCE_DIR}/tests/*.h")
set(bad "")
foreach(f ${srcs})
  execute_process(COMMAND ${CLANG_FORMAT} --dry-run --Werror --style=file "${f}"
    RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET WORKING_DIRECTORY "${SOURCE_DIR}")
  if(NOT rc EQUAL 0)
    list(APPEND bad "${f}")
  endif()
endforeach()
if(bad)
  string(REPLACE ";" "\n" msg "${bad}")
  message(FATAL_ERROR "not formatted as .clang-format says (clang-format-14 -i <file>):\n${msg}")
endif()
list(LENGTH srcs n)
message(STATUS "${n} C++ files follow .clang-format")
