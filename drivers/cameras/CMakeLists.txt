# Cameras: the interface and the real backends (V4L2 behind a syscall seam, Aravis).
set(_sources camera_device.cpp)
set(_deps toonstage_drivers_common toonstage_core_stage toonstage_core_common opencv_core
          opencv_imgproc opencv_imgcodecs Threads::Threads)
set(_private "")
if(TOONSTAGE_WITH_ARAVIS)
  list(APPEND _sources aravis/aravis_camera.cpp)
  list(APPEND _private PkgConfig::ARAVIS)
endif()
toonstage_library(toonstage_drivers_cameras SOURCES ${_sources} DEPS ${_deps} PRIVATE_DEPS ${_private})
if(TOONSTAGE_WITH_ARAVIS)
  target_compile_definitions(toonstage_drivers_cameras PUBLIC TOONSTAGE_HAVE_ARAVIS=1)
endif()
