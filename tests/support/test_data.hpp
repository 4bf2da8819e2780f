#pragma once
// Test helpers shared by every suite.
#include <filesystem>
#include <optional>
#include <string>

namespace toonstage::test {

// The real sample files: $TOONSTAGE_SHARED_DATA when set, else the repository's tests/data
// (copies, see tests/data/README.md), else ../shared/data beside the checkout.
std::optional<std::filesystem::path> shared_data_dir();

// A file of that data set (same relative layout in each). When it is absent the calling test is
// skipped with a message that says so; use as:  auto f =
// shared_data_file("bvh/cmu_12_01_walk.bvh");
//                                  if (!f) GTEST_SKIP() << skip_reason();
std::optional<std::filesystem::path> shared_data_file(const std::string& relative);
std::string skip_reason();

// The repository root and the build directory.
std::filesystem::path source_dir();
std::filesystem::path binary_dir();

// A fresh empty directory under the build tree, removed when the object dies.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "toonstage-test");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace toonstage::test
