# libFuzzer targets (UKMD_FUZZ; the debug preset): one per reader of outside bytes. ctest label
# `fuzz`: fuzz/corpus builds the seed corpora, then each fuzz/<target> runs its count of
# UKMD_FUZZ_RUNS inputs from seed 1. Longer: tests/fuzz/fuzz.sh run build/debug/tests/fuzz/fuzz_<target>
# build/debug/fuzz/corpus/<target> <seconds> <artifacts dir> (README "Fuzzing").
set(UKMD_FUZZ_SECONDS 120 CACHE STRING "Seconds each fuzz target may run under ctest at most")
set(fuzz_root ${PROJECT_BINARY_DIR}/fuzz)

add_executable(fuzz_seeds seeds.cpp)
target_link_libraries(fuzz_seeds PRIVATE ukmd::pipeline ukmd_flags)
add_test(NAME fuzz/corpus
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fuzz.sh corpus $<TARGET_FILE_DIR:ukmd-gen> $<TARGET_FILE:fuzz_seeds>
    ${UKMD_TEST_DATA} ${fuzz_root}/corpus)
set_tests_properties(fuzz/corpus PROPERTIES FIXTURES_SETUP fuzz_corpus LABELS fuzz TIMEOUT 300)

# Inputs per target under ctest, about 15 s each on a 2-core machine of 2026 (the targets'
# speeds differ 15-fold). A count, not a time, so that a run repeats exactly; the seconds
# cap a slow machine.
set(UKMD_FUZZ_RUNS obj=250000 shape_json=20000 checkpoint=50000 shape_result=150000 state=400000
  CACHE STRING "Inputs each fuzz target runs under ctest (target=count ...)")
foreach(target obj shape_json checkpoint shape_result state)
  set(runs -1)
  foreach(entry ${UKMD_FUZZ_RUNS})
    if(entry MATCHES "^${target}=([0-9]+)$")
      set(runs ${CMAKE_MATCH_1})
    endif()
  endforeach()
  add_executable(fuzz_${target} ${target}.fuzz.cpp)
  target_link_libraries(fuzz_${target} PRIVATE ukmd::pipeline ukmd_flags)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  add_test(NAME fuzz/${target}
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fuzz.sh run $<TARGET_FILE:fuzz_${target}> ${fuzz_root}/corpus/${target}
      ${UKMD_FUZZ_SECONDS} ${fuzz_root}/artifacts/${target} ${runs})
  set_tests_properties(fuzz/${target} PROPERTIES FIXTURES_REQUIRED fuzz_corpus LABELS fuzz
    TIMEOUT 900)
endforeach()
