# nanoflann (Debian: libnanoflann-dev). Header-only KD-tree over our own point storage.
if(TARGET nanoflann::nanoflann)
  return()
endif()
find_package(nanoflann REQUIRED)
