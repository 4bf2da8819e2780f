# Surfaces: meshes and their I/O, the procedural performer, skinning, cages, coordinates and the
# cage filter.
toonstage_library(toonstage_core_surface
  SOURCES mesh.cpp skinning.cpp cage.cpp
  DEPS toonstage_core_motion Eigen3::Eigen)
