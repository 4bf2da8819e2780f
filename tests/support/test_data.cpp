#include "tests/support/test_data.hpp"

#include <cstdlib>
#include <random>

namespace toonstage::test {

std::optional<std::filesystem::path> shared_data_dir() {
  if (const char* env = std::getenv("TOONSTAGE_SHARED_DATA"); env && *env) {
    if (std::filesystem::is_directory(env)) return std::filesystem::path(env);
    return std::nullopt;
  }
  // The copies in the repository first (tests/data, see its README), so a fresh clone runs
  // every test; then ../shared/data beside the checkout.
  for (const auto& candidate :
       {std::filesystem::path(TOONSTAGE_SOURCE_DIR) / "tests" / "data",
        std::filesystem::path(TOONSTAGE_SOURCE_DIR) / ".." / "shared" / "data"}) {
    if (std::filesystem::is_directory(candidate)) return std::filesystem::canonical(candidate);
  }
  return std::nullopt;
}

std::optional<std::filesystem::path> shared_data_file(const std::string& relative) {
  if (const char* env = std::getenv("TOONSTAGE_SHARED_DATA"); env && *env) {
    const auto p = std::filesystem::path(env) / relative;
    if (std::filesystem::exists(p)) return p;
    return std::nullopt;
  }
  for (const auto& dir : {std::filesystem::path(TOONSTAGE_SOURCE_DIR) / "tests" / "data",
                          std::filesystem::path(TOONSTAGE_SOURCE_DIR) / ".." / "shared" / "data"}) {
    const auto p = dir / relative;
    if (std::filesystem::exists(p)) return std::filesystem::canonical(p);
  }
  return std::nullopt;
}

std::string skip_reason() {
  return "the real capture files are missing: neither tests/data nor ../shared/data has this "
         "file (or $TOONSTAGE_SHARED_DATA points elsewhere); set TOONSTAGE_SHARED_DATA to run "
         "this test";
}

std::filesystem::path source_dir() {
  return TOONSTAGE_SOURCE_DIR;
}
std::filesystem::path binary_dir() {
  return TOONSTAGE_BINARY_DIR;
}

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
