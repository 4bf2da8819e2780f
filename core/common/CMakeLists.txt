configure_file(version.hpp.in "${PROJECT_BINARY_DIR}/generated/core/common/version.hpp" @ONLY)
toonstage_library(toonstage_core_common
  SOURCES log.cpp error.cpp thread_priority.cpp
  DEPS spdlog::spdlog Eigen3::Eigen)
target_include_directories(toonstage_core_common PUBLIC "${PROJECT_BINARY_DIR}/generated")
