# The real backends by name (markers, cameras, sync, surface). The simulated ones are sim/stage's; the
# host's factory (firmware-host/daemon/device_factory.hpp) picks between the two.
toonstage_library(toonstage_drivers_factory
  SOURCES device_factory.cpp
  DEPS toonstage_drivers_markers toonstage_drivers_cameras toonstage_drivers_sync
       toonstage_drivers_surfaces
       toonstage_drivers_common toonstage_core_common)
