toonstage_test(toonstage_render_tests
  SOURCES toon_renderer_test.cpp toon_map_test.cpp frame_encode_test.cpp outline_edges_test.cpp
          gallery_helpers_test.cpp
  DEPS toonstage_core_render
  LABELS unit)

# Renderers on several threads at once (the simulated stage's use): llvmpipe's shared screen.
toonstage_test(toonstage_render_concurrency_tests
  SOURCES concurrent_render_test.cpp
  DEPS toonstage_core_render
  LABELS unit)

# The demo figure against a stored golden image (needs the simulated performer).
toonstage_test(toonstage_render_golden_tests
  SOURCES golden_test.cpp
  DEPS toonstage_core_render toonstage_sim_performer
  LABELS sim)

# The outline searched around candidate mesh edges against the every-pixel search, on the sphere,
# the simulated performer and (from tests/data) the MakeHuman base mesh.
toonstage_test(toonstage_render_outline_search_tests
  SOURCES outline_search_test.cpp
  DEPS toonstage_core_render toonstage_sim_performer
  LABELS sim data)

# `toonstage gallery` as a user runs it, on the first frames of the CMU jump (tests/data).
if(TARGET toonstage)
  toonstage_test(toonstage_gallery_cli_tests
    SOURCES gallery_cli_test.cpp
    DEPS opencv_core opencv_imgproc opencv_imgcodecs nlohmann_json::nlohmann_json
    LABELS data sim)
  target_compile_definitions(toonstage_gallery_cli_tests PRIVATE
    TOONSTAGE_CLI="$<TARGET_FILE:toonstage>")
  add_dependencies(toonstage_gallery_cli_tests toonstage)
endif()
