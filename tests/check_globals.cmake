# Fails when a ukmd library defines global data that is writable at run time (the project
# keeps no global state): any ukmd symbol in .data, .bss, .tdata or .tbss of libukmd_*.a.
# .data.rel.ro (constexpr tables holding pointers) is read-only after relocation and allowed;
# a function-local `static const std::set` lands in .bss and is refused: use constexpr tables.
file(GLOB libs ${UKMD_BINARY_DIR}/libukmd_*.a)
if(NOT libs)
  message(FATAL_ERROR "no ukmd libraries found in ${UKMD_BINARY_DIR}")
endif()
set(found "")
foreach(lib ${libs})
  execute_process(COMMAND nm -C --defined-only --format=sysv ${lib} OUTPUT_VARIABLE out RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "nm failed on ${lib}")
  endif()
  string(REPLACE "\n" ";" lines "${out}")
  foreach(line ${lines})
    # sysv rows: name|value|class|type|size|line|section
    if(line MATCHES "^(.*ukmd::[^|]*)\\|.*\\|(\\.t?bss|\\.t?data)(\\.[^|]*)?[ ]*$")
      set(symbol "${CMAKE_MATCH_1} (${CMAKE_MATCH_2})")  # the next MATCHES resets CMAKE_MATCH_*
      if(NOT line MATCHES "\\.data\\.rel\\.ro")
        string(APPEND found "  ${lib}: ${symbol}\n")
      endif()
    endif()
  endforeach()
endforeach()
if(found)
  message(FATAL_ERROR "mutable globals in ukmd libraries:\n${found}")
endif()
message(STATUS "no mutable globals in ${libs}")
