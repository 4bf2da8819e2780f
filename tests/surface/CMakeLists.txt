toonstage_test(toonstage_performer_tests
  SOURCES performer_test.cpp
  DEPS toonstage_sim_performer
  LABELS unit)
