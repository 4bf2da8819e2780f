# Simulated cameras: timing, drops and delays around a FrameSource (test pattern, or the
# performer rendered through core/render).
toonstage_library(toonstage_sim_cameras
  SOURCES sim_camera.cpp
  DEPS toonstage_drivers_cameras toonstage_core_stage opencv_imgproc Threads::Threads)
