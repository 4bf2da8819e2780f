toonstage_test(toonstage_filter_tests
  SOURCES cartoon_filter_test.cpp motion_filter_test.cpp
  DEPS toonstage_core_filter
  LABELS unit)
