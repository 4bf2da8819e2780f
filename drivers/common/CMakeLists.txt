# What every device interface shares: state, health counters, backoff, device info.
toonstage_library(toonstage_drivers_common
  SOURCES device.cpp sequence.cpp playback_thread.cpp
  DEPS toonstage_core_stage toonstage_core_common)
