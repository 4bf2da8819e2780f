# Appearance (paper §4.2): calibrated cameras, projective colour, diffusion-contraction.
toonstage_library(toonstage_core_appearance
  SOURCES camera.cpp projective_colour.cpp diffusion_contraction.cpp calibration.cpp
          colour_io.cpp depth_raster.cpp
  DEPS toonstage_core_common toonstage_core_surface Eigen3::Eigen
       opencv_core opencv_calib3d opencv_imgproc opencv_aruco)
