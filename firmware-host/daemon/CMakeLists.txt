# toonstaged and its library, toonstage_host (config, pipeline, monitor server, OSC, recorder,
# sd_notify), which the CLI's client commands and the tests link.

# config/sim-stage.yaml is compiled in as the embedded default.
set(_sim_yaml "${PROJECT_SOURCE_DIR}/config/sim-stage.yaml")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${_sim_yaml}")
file(READ "${_sim_yaml}" TOONSTAGE_SIM_STAGE_YAML)
configure_file(embedded_config.cpp.in "${CMAKE_CURRENT_BINARY_DIR}/embedded_config.cpp" @ONLY)

set(_host_sources
  config_reader.cpp
  config.cpp
  latency_stats.cpp
  broadcaster.cpp
  auth.cpp
  connection_gate.cpp
  monitor_server.cpp
  monitor_page.cpp
  osc_sender.cpp
  vmc_sender.cpp
  params_store.cpp
  pose_solve_stage.cpp
  stylize_stage.cpp
  pose_output_stage.cpp
  journal.cpp
  mjpeg_avi.cpp
  recorder.cpp
  notify.cpp
  device_factory.cpp
  stage_devices.cpp
  camera_overlay.cpp
  pipeline.cpp
  daemon.cpp
  client.cpp
  "${CMAKE_CURRENT_BINARY_DIR}/embedded_config.cpp")

toonstage_library(toonstage_host
  SOURCES ${_host_sources}
  DEPS toonstage_core_common toonstage_core_stage toonstage_core_motion toonstage_core_filter
       toonstage_core_stretch toonstage_core_surface toonstage_core_appearance
       toonstage_core_render toonstage_drivers_factory toonstage_sim yaml-cpp
       nlohmann_json::nlohmann_json Threads::Threads opencv_core opencv_imgcodecs opencv_videoio
  PRIVATE_DEPS toonstage_drivers_surfaces ZLIB::ZLIB PkgConfig::HTTPLIB PkgConfig::LIBLO
               PkgConfig::LIBSYSTEMD)

toonstage_executable(toonstaged
  SOURCES main.cpp
  DEPS toonstage_host CLI11::CLI11)
