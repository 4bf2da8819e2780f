toonstage_test(toonstage_common_tests
  SOURCES thread_priority_test.cpp
  DEPS toonstage_core_common
  LABELS unit)
