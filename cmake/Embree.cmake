# Embree 3 (Debian: libembree-dev). BVHs for closest-point queries and ray casting.
if(TARGET embree)
  return()
endif()
find_package(embree 3 REQUIRED)
