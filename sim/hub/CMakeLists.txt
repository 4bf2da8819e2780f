# The marker hub firmware emulator: the real wire codec on one end of a socketpair.
toonstage_library(toonstage_sim_hub
  SOURCES hub_emulator.cpp
  DEPS toonstage_drivers_markers toonstage_core_motion toonstage_core_stage Threads::Threads)
