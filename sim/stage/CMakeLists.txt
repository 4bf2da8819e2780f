# The simulated stage model (performer-driven marker model and camera frames) and the device
# factory that builds every backend by name.
toonstage_library(toonstage_sim_stage
  SOURCES performer_sources.cpp device_factory.cpp
  DEPS toonstage_sim_hub toonstage_sim_cameras toonstage_sim_sync toonstage_sim_performer
       toonstage_drivers_markers toonstage_drivers_cameras toonstage_drivers_sync
       toonstage_core_render toonstage_core_surface toonstage_core_appearance toonstage_core_motion)
if(TARGET toonstage_sim_usb)
  target_link_libraries(toonstage_sim_stage PUBLIC toonstage_sim_usb)
endif()
if(TARGET toonstage_sim_v4l2)
  target_link_libraries(toonstage_sim_stage PUBLIC toonstage_sim_v4l2)
endif()
