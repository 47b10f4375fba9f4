# OpenMP from the compiler. The only threading layer; every use goes through engine/parallel.h.
if(TARGET OpenMP::OpenMP_CXX)
  return()
endif()
find_package(OpenMP REQUIRED COMPONENTS CXX)
