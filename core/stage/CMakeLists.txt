# Stage frame types, clock fitting, the synchroniser and the rolling window: pure logic over
# timestamped frames.
toonstage_library(toonstage_core_stage
  SOURCES frames.cpp clock_fit.cpp synchroniser.cpp
  DEPS toonstage_core_common Eigen3::Eigen opencv_core)
