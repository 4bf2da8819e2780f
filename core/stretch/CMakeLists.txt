# The stretchable skeletal optimisation (§3.2): skeletal Laplacian, prefactored solver,
# constraint sources and the clip pipeline.
toonstage_library(toonstage_core_stretch
  SOURCES stretch_solver.cpp stretch_params.cpp skeletal_stylizer.cpp stretch_clip.cpp
  DEPS toonstage_core_filter toonstage_core_motion toonstage_core_common Eigen3::Eigen
  # yaml-cpp parses the edits file only (a pure parser).
  PRIVATE_DEPS yaml-cpp)
