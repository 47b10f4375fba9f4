# Eigen (Debian: libeigen3-dev). Header-only linear algebra for 3x3 frames and small solves.
if(TARGET Eigen3::Eigen)
  return()
endif()
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
