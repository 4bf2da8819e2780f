# The simulated stage model (performer-driven marker model and camera frames) and the simulated
# backends by name (the real ones are drivers/factory's).
toonstage_library(toonstage_sim_stage
  SOURCES performer_sources.cpp sim_devices.cpp
  DEPS toonstage_sim_hub toonstage_sim_cameras toonstage_sim_sync toonstage_sim_performer
       toonstage_drivers_markers toonstage_drivers_cameras toonstage_drivers_sync
       toonstage_drivers_common
       toonstage_core_render toonstage_core_surface toonstage_core_appearance toonstage_core_motion)
