toonstage_test(toonstage_daemon_tests
  SOURCES config_test.cpp queue_stats_test.cpp auth_test.cpp recorder_test.cpp
  DEPS toonstage_host
  LABELS unit)
toonstage_test(toonstage_monitor_tests
  SOURCES monitor_test.cpp
  DEPS toonstage_host PkgConfig::HTTPLIB PkgConfig::LIBLO
  LABELS network)
# The host's device factory (drivers/factory's real backends, sim/stage's simulated ones).
toonstage_test(toonstage_device_factory_tests
  SOURCES device_factory_test.cpp
  DEPS toonstage_host toonstage_drivers_factory toonstage_sim_stage opencv_imgproc
  LABELS sim)
