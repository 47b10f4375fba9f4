# fmt (Debian: libfmt-dev). Formatting for messages and tables.
if(TARGET fmt::fmt)
  return()
endif()
find_package(fmt REQUIRED)
