# Soak support (scripts/soak.sh): the take checker that re-reads every take written during a
# soak with the project's own readers. Not a CTest test: the soak runs from scripts/test.sh.
toonstage_executable(soak_check_take
  SOURCES check_take.cpp
  DEPS toonstage_core_motion nlohmann_json::nlohmann_json opencv_videoio)
target_include_directories(soak_check_take PRIVATE "${PROJECT_SOURCE_DIR}")
