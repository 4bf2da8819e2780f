toonstage_test(toonstage_motion_tests
  SOURCES skeleton_test.cpp
  DEPS toonstage_core_motion
  LABELS unit)
