# End-to-end tests: the real toonstaged and toonstage binaries with real peers.
toonstage_test(toonstage_e2e_tests
  SOURCES e2e_test.cpp
  DEPS toonstage_core_motion nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs
       opencv_imgproc opencv_videoio PkgConfig::HTTPLIB
  LABELS sim network browser
  TIMEOUT 120
  RUN_SERIAL)
add_dependencies(toonstage_e2e_tests toonstaged toonstage)
target_compile_definitions(toonstage_e2e_tests PRIVATE
  TOONSTAGED_BIN="$<TARGET_FILE:toonstaged>"
  TOONSTAGE_BIN="$<TARGET_FILE:toonstage>")

# A character file as the toon figure (character: in the config), and one that cannot be used.
toonstage_test(toonstage_character_e2e_tests
  SOURCES character_e2e_test.cpp
  DEPS nlohmann_json::nlohmann_json PkgConfig::HTTPLIB
  LABELS sim network data
  TIMEOUT 180
  RUN_SERIAL)
add_dependencies(toonstage_character_e2e_tests toonstaged)
target_compile_definitions(toonstage_character_e2e_tests PRIVATE
  TOONSTAGED_BIN="$<TARGET_FILE:toonstaged>")
