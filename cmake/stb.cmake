# stb (Debian: libstb-dev). stb_image_write for PNG output; header-only use.
if(TARGET ukmd_stb)
  return()
endif()
find_path(UKMD_STB_INCLUDE_DIR stb_image_write.h PATH_SUFFIXES stb REQUIRED)
add_library(ukmd_stb INTERFACE)
target_include_directories(ukmd_stb SYSTEM INTERFACE ${UKMD_STB_INCLUDE_DIR})
