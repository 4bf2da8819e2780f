toonstage_test(toonstage_drivers_tests
  SOURCES hub_protocol_test.cpp sequence_test.cpp
  DEPS toonstage_drivers_markers
  LABELS unit)
