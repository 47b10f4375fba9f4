# CLI11 (Debian: libcli11-dev). Command lines of the tools only; libraries never read argv.
if(TARGET CLI11::CLI11)
  return()
endif()
find_package(CLI11 REQUIRED)
