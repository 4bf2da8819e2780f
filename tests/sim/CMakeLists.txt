toonstage_test(toonstage_sim_tests
  SOURCES hub_emulator_test.cpp
  DEPS toonstage_sim_hub toonstage_drivers_markers
  LABELS sim)

toonstage_test(toonstage_sim_stage_tests
  SOURCES device_factory_test.cpp
  DEPS toonstage_sim_stage opencv_imgproc
  LABELS sim)
