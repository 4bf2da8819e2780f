toonstage_test(toonstage_render_tests
  SOURCES toon_renderer_test.cpp toon_map_test.cpp
  DEPS toonstage_core_render
  LABELS unit)
