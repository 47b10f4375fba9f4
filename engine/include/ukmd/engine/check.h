// Always-on checks for API misuse and bad input, in two tiers: UKMD_CHECK* throw a
// std::invalid_argument carrying both values and file:line (used when an op or object is
// built: shapes, sizes, empty input); plain assert() is for inner loops only.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace ukmd {

// Thrown for malformed input data (files, fields); the message names the file and the place.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

namespace detail {
[[noreturn]] inline void check_failed(const char* file, int line, const std::string& what) {
  std::ostringstream os;
  os << what << " (" << file << ":" << line << ")";
  throw std::invalid_argument(os.str());
}
}  // namespace detail

}  // namespace ukmd

// UKMD_CHECK(cond, msg): msg is streamed, e.g. UKMD_CHECK(n > 0, "[chamfer] empty cloud " << i).
#define UKMD_CHECK(cond, msg)                                           \
  do {                                                                  \
    if (!(cond)) {                                                      \
      std::ostringstream ukmd_os_;                                      \
      ukmd_os_ << msg;                                                  \
      ::ukmd::detail::check_failed(__FILE__, __LINE__, ukmd_os_.str()); \
    }                                                                   \
  } while (0)

#define UKMD_CHECK_EQ(a, b, msg) UKMD_CHECK((a) == (b), msg << ": " #a " = " << (a) << ", " #b " = " << (b))
