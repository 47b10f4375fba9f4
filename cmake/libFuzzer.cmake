# libFuzzer (clang's -fsanitize=fuzzer; Debian: clang-14, libclang-rt-14-dev, libfuzzer-14-dev).
# Coverage-guided fuzzing of the parsers in tests/fuzz (UKMD_FUZZ, on in the debug preset).
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_FLAGS -fsanitize=fuzzer)
check_cxx_source_compiles([[
#include <cstddef>
#include <cstdint>
extern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }
]] UKMD_HAVE_LIBFUZZER)
unset(CMAKE_REQUIRED_FLAGS)
if(NOT UKMD_HAVE_LIBFUZZER)
  message(FATAL_ERROR "UKMD_FUZZ needs clang with libFuzzer: apt-get install clang-14 libclang-rt-14-dev "
                      "libfuzzer-14-dev, and configure with CMAKE_CXX_COMPILER=clang++-14 (the debug preset does)")
endif()
