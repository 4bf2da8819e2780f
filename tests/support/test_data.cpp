#include "tests/support/test_data.hpp"

#include <cstdlib>
#include <random>

namespace toonstage::test {

std::optional<std::filesystem::path> shared_data_dir() {
  if (const char* env = std::getenv("TOONSTAGE_SHARED_DATA"); env && *env) {
    if (std::filesystem::is_directory(env)) return std::filesystem::path(env);
    return std::nullopt;
  }
  const auto candidate = std::filesystem::path(TOONSTAGE_SOURCE_DIR) / ".." / "shared" / "data";
  if (std::filesystem::is_directory(candidate)) return std::filesystem::canonical(candidate);
  return std::nullopt;
}

std::optional<std::filesystem::path> shared_data_file(const std::string& relative) {
  auto dir = shared_data_dir();
  if (!dir) return std::nullopt;
  auto p = *dir / relative;
  if (!std::filesystem::exists(p)) return std::nullopt;
  return p;
}

std::string skip_reason() {
  return "../shared/data (the real capture files) is not present beside the checkout; "
         "set TOONSTAGE_SHARED_DATA to run this test";
}

std::filesystem::path source_dir() { return TOONSTAGE_SOURCE_DIR; }
std::filesystem::path binary_dir() { return TOONSTAGE_BINARY_DIR; }

TempDir::TempDir(const std::string& prefix) {
  std::random_device rd;
  const auto base = std::filesystem::path(TOONSTAGE_BINARY_DIR) / "test-tmp";
  std::filesystem::create_directories(base);
  for (;;) {
    path_ = base / (prefix + "-" + std::to_string(rd()));
    if (std::filesystem::create_directory(path_)) break;
  }
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

}  // namespace toonstage::test
