# The cartoon animation filter (LoG, review + live modes) and its rotation-aware motion wrapper.
toonstage_library(toonstage_core_filter
  SOURCES cartoon_filter.cpp motion_filter.cpp
  DEPS toonstage_core_motion toonstage_core_common Eigen3::Eigen)
