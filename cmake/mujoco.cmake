# MuJoCo (Debian: libmujoco-dev). A real simulator for ukmd-simcheck, which loads the exported
# URDF / MJCF models and sweeps their joints; only that tool links it. Without it the rest
# builds as before and the simulator tests are not registered (a status line says so).
if(TARGET mujoco::mujoco)
  return()
endif()
find_package(mujoco CONFIG QUIET)
if(NOT mujoco_FOUND)
  message(STATUS "MuJoCo not found (apt-get install libmujoco-dev): ukmd-simcheck is not built")
endif()
