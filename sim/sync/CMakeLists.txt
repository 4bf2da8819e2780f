# A simulated GPIO line behind the sync backend's seam (no GPIO chip here).
toonstage_library(toonstage_sim_sync
  SOURCES simulated_gpio.cpp
  DEPS toonstage_drivers_sync toonstage_core_stage)
