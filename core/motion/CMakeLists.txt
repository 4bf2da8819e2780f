# Motion data: skeleton model + FK, BVH and C3D I/O, marker sets and markers-to-skeleton.
toonstage_library(toonstage_core_motion
  SOURCES skeleton.cpp bvh.cpp c3d.cpp
  DEPS toonstage_core_common Eigen3::Eigen)
