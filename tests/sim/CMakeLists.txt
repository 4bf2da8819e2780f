toonstage_test(toonstage_sim_tests
  SOURCES hub_emulator_test.cpp
  DEPS toonstage_sim_hub toonstage_drivers_markers
  LABELS sim)

