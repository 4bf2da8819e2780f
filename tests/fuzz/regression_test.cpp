// Replays every stored fuzz input through its target in the normal (gcc) build: the crash
// reproducers under tests/fuzz/regressions/<target>/, the project-made seeds under
// tests/fuzz/seeds/<target>/ and the minimised corpora under tests/fuzz/corpus/<target>/.
// A failure names the input file; reproduce it in the fuzz build with
// `build-fuzz/tests/fuzz/fuzz_<target> FILE`.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_target.hpp"

extern "C" int toonstage_fuzz_bvh(const std::uint8_t*, std::size_t);
extern "C" int toonstage_fuzz_hub(const std::uint8_t*, std::size_t);
extern "C" int toonstage_fuzz_config(const std::uint8_t*, std::size_t);
extern "C" int toonstage_fuzz_api_json(const std::uint8_t*, std::size_t);
extern "C" int toonstage_fuzz_c3d(const std::uint8_t*, std::size_t);
extern "C" int toonstage_fuzz_c3d_params(const std::uint8_t*, std::size_t);

namespace {

using Entry = int (*)(const std::uint8_t*, std::size_t);

struct Target {
  const char* name;
  Entry entry;
};

std::vector<std::filesystem::path> inputs_of(const std::string& target) {
  std::vector<std::filesystem::path> files;
  const std::filesystem::path root(TOONSTAGE_FUZZ_INPUTS_DIR);
  for (const char* kind : {"regressions", "seeds", "corpus"}) {
    const auto dir = root / kind / target;
    if (!std::filesystem::is_directory(dir)) continue;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
      if (e.is_regular_file() && e.path().filename().string().front() != '.') {
        files.push_back(e.path());
      }
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

class FuzzRegression : public testing::TestWithParam<Target> {};

TEST_P(FuzzRegression, EveryStoredInputPasses) {
  const Target t = GetParam();
  const auto files = inputs_of(t.name);
  // Every target has at least its seeds: an empty list means the inputs went missing.
  ASSERT_FALSE(files.empty()) << "no inputs for fuzz target " << t.name;
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    std::ifstream in(f, std::ios::binary);
    ASSERT_TRUE(in) << "cannot read " << f;
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)),
                                  std::istreambuf_iterator<char>());
    try {
      t.entry(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
    } catch (const std::exception& e) {
      ADD_FAILURE() << f << ": " << e.what();
    }
  }
}

const Target kTargets[] = {
    {"bvh", toonstage_fuzz_bvh},       {"hub", toonstage_fuzz_hub},
    {"config", toonstage_fuzz_config}, {"api_json", toonstage_fuzz_api_json},
    {"c3d", toonstage_fuzz_c3d},       {"c3d_params", toonstage_fuzz_c3d_params},
};

INSTANTIATE_TEST_SUITE_P(Targets, FuzzRegression, testing::ValuesIn(kTargets),
                         [](const testing::TestParamInfo<Target>& i) {
                           return std::string(i.param.name);
                         });

}  // namespace
