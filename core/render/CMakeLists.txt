# Toon renderer (paper §4.2): OpenGL ES 3 through headless EGL (Mesa surfaceless / llvmpipe in
# CI, the device GPU on a stage box), photo-real and depth renders for simulated cameras and
# visibility, toon maps, frame encoding.
toonstage_library(toonstage_core_render
  SOURCES egl_context.cpp outline_edges.cpp toon_map.cpp toon_renderer.cpp frame_encode.cpp
          capsule_mesh.cpp layer_composite.cpp caption.cpp line_plot.cpp
  DEPS toonstage_core_appearance toonstage_core_surface toonstage_core_common
       opencv_core opencv_imgproc opencv_imgcodecs
  PRIVATE_DEPS PkgConfig::EGL PkgConfig::GLESV2)
