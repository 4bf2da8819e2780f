toonstage_test(toonstage_drivers_tests
  SOURCES hub_protocol_test.cpp sequence_test.cpp
  DEPS toonstage_drivers_markers
  LABELS unit)

# Against real arv-fake-gv-camera-0.8 processes on loopback (they share GVCP's fixed port, so
# these run one at a time).
if(TOONSTAGE_WITH_ARAVIS)
  add_executable(toonstage_aravis_tests aravis_camera_test.cpp)
  target_link_libraries(toonstage_aravis_tests PRIVATE toonstage_warnings toonstage_testsupport
                        toonstage_drivers_cameras GTest::gtest GTest::gtest_main)
  gtest_discover_tests(toonstage_aravis_tests PROPERTIES LABELS network TIMEOUT 60
                       RESOURCE_LOCK gvcp-loopback DISCOVERY_TIMEOUT 60)
endif()

# The camera contract against the sim camera and the V4L2 backend over the V4L2 emulation.
set(_camera_test_deps toonstage_drivers_cameras toonstage_sim_cameras)
if(TARGET toonstage_sim_v4l2)
  list(APPEND _camera_test_deps toonstage_sim_v4l2)
endif()
toonstage_test(toonstage_camera_contract_tests
  SOURCES camera_contract_test.cpp
  DEPS ${_camera_test_deps}
  LABELS sim)

toonstage_test(toonstage_sync_tests
  SOURCES sync_line_test.cpp
  DEPS toonstage_sim_sync toonstage_drivers_sync
  LABELS sim)

# The marker source contract (hub emulator, libusb over the emulated bus, C3D, BVH playback).
set(_marker_test_deps toonstage_drivers_markers toonstage_sim_hub toonstage_sim_performer
                      toonstage_core_motion)
if(TARGET toonstage_sim_usb)
  list(APPEND _marker_test_deps toonstage_sim_usb)
endif()
toonstage_test(toonstage_marker_contract_tests
  SOURCES marker_source_contract_test.cpp
  DEPS ${_marker_test_deps}
  LABELS sim)

# The dense surface source: a folder of mesh frames played as a capture.
toonstage_test(toonstage_surface_source_tests
  SOURCES surface_playback_test.cpp
  DEPS toonstage_drivers_surfaces
  LABELS unit)
