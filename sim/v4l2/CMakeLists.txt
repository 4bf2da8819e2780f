# User-space emulation of a V4L2 capture device at the V4l2Syscalls seam (no /dev/video here).
toonstage_library(toonstage_sim_v4l2
  SOURCES fake_v4l2.cpp
  DEPS toonstage_drivers_cameras toonstage_sim_cameras opencv_imgproc opencv_imgcodecs)
