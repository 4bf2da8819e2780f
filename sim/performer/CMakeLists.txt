# The procedural performer (template mesh + colour pattern, CMU-compatible skeleton, skin weights,
# procedural motion). Used by the simulated stage, the demo and tests.
toonstage_library(toonstage_sim_performer
  SOURCES performer.cpp
  DEPS toonstage_core_surface toonstage_core_motion Eigen3::Eigen)
