# Open MPI (Debian: openmpi-bin, libopenmpi-dev). Only ukmd-run links it, to share one run among
# ranks (pipeline/run/work_share.h); without it, or with -DUKMD_MPI=OFF, everything builds as
# before and the MPI test reports itself skipped. The debug preset turns it off: Open MPI's own
# allocations, alive at exit, read as leaks to AddressSanitizer.
option(UKMD_MPI "build ukmd-run with MPI when MPI is found" ON)
if(UKMD_MPI AND NOT TARGET MPI::MPI_CXX)
  find_package(MPI COMPONENTS CXX QUIET)
  if(NOT MPI_CXX_FOUND)
    message(STATUS "MPI not found (apt-get install openmpi-bin libopenmpi-dev): ukmd-run is built without it")
  endif()
endif()
