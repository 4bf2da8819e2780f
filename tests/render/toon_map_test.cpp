#include "core/render/toon_map.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "core/common/error.hpp"
#include "tests/support/test_data.hpp"

namespace tr = toonstage::render;

TEST(ToonMapFile, ShippedDefaultEqualsBuiltIn) {
  const auto m =
      tr::load_toon_map(toonstage::test::source_dir() / "config/toonmaps/blue-to-black.yaml");
  EXPECT_EQ(m.levels, tr::default_toon_map().levels);
  EXPECT_EQ(m.name, "blue-to-black");
  EXPECT_NO_THROW(
      tr::load_toon_map(toonstage::test::source_dir() / "config/toonmaps/warm-three-tone.yaml"));
}

TEST(ToonMapFile, BadFilesNameTheLine) {
  toonstage::test::TempDir dir;
  const auto f = dir.path() / "bad.yaml";
  std::ofstream(f) << "%YAML:1.0\n---\nname: x\nlevels:\n  - [0, 0, 0]\n  - [0, 300, 0]\n";
  try {
    tr::load_toon_map(f);
    FAIL();
  } catch (const toonstage::ParseError& e) {
    EXPECT_EQ(e.line().value_or(0), 4u) << e.what();
  }
  std::ofstream(dir.path() / "empty.yaml") << "%YAML:1.0\n---\nlevels: []\n";
  EXPECT_THROW(tr::load_toon_map(dir.path() / "empty.yaml"), toonstage::ParseError);
  std::ofstream(dir.path() / "pair.yaml") << "%YAML:1.0\n---\nlevels: [[1, 2]]\n";
  EXPECT_THROW(tr::load_toon_map(dir.path() / "pair.yaml"), toonstage::ParseError);
  EXPECT_THROW(tr::load_toon_map(dir.path() / "nope.yaml"), toonstage::ParseError);
}
