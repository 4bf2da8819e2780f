# Surfaces: meshes and their I/O, the procedural performer, skinning, cages, coordinates and the
# cage filter.
toonstage_library(toonstage_core_surface
  SOURCES mesh.cpp skinning.cpp cage.cpp mean_value_coordinates.cpp cage_weights.cpp
          harmonic_coordinates.cpp grid_multigrid.cpp cage_filter.cpp mesh_io.cpp retarget.cpp
          heat_weights.cpp position_retarget.cpp joint_map.cpp character_fit.cpp
  DEPS toonstage_core_motion toonstage_core_filter toonstage_core_common Eigen3::Eigen
  PRIVATE_DEPS toonstage_cholmod assimp::assimp yaml-cpp)
