toonstage_test(toonstage_stage_tests
  SOURCES synchroniser_test.cpp
  DEPS toonstage_core_stage
  LABELS unit)
