toonstage_test(toonstage_appearance_tests
  SOURCES camera_test.cpp calibration_test.cpp colour_io_test.cpp diffusion_contraction_test.cpp
  DEPS toonstage_core_appearance
  LABELS unit)

# Projective colour needs rendered frames and depth maps (llvmpipe), and the simulated performer.
toonstage_test(toonstage_appearance_colour_tests
  SOURCES projective_colour_test.cpp
  DEPS toonstage_core_appearance toonstage_core_render toonstage_sim_performer
  LABELS sim)

# The CLI commands of this area, run as a user would.
if(TARGET toonstage)
  toonstage_test(toonstage_appearance_cli_tests
    SOURCES cli_test.cpp
    DEPS toonstage_core_appearance toonstage_core_surface opencv_imgcodecs
    LABELS unit)
  target_compile_definitions(toonstage_appearance_cli_tests PRIVATE
    TOONSTAGE_CLI="$<TARGET_FILE:toonstage>")
  add_dependencies(toonstage_appearance_cli_tests toonstage)
endif()
