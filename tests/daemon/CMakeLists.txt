toonstage_test(toonstage_daemon_tests
  SOURCES config_test.cpp
  DEPS toonstage_host
  LABELS unit)
