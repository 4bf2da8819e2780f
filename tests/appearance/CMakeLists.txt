toonstage_test(toonstage_appearance_tests
  SOURCES camera_test.cpp
  DEPS toonstage_core_appearance
  LABELS unit)
