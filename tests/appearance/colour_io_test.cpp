#include "core/appearance/colour_io.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "core/common/error.hpp"
#include "tests/support/test_data.hpp"

namespace ta = toonstage::appearance;

TEST(ColourIo, RoundTripAndErrors) {
  toonstage::test::TempDir dir;
  Eigen::MatrixXf C(3, 3);
  C << 0.1f, 0.2f, 0.3f, 1.0f, 0.0f, 0.5f, 0.25f, 0.75f, 0.125f;
  ta::write_vertex_colours(dir.path() / "c.txt", C);
  EXPECT_LT((ta::read_vertex_colours(dir.path() / "c.txt", 3) - C).cwiseAbs().maxCoeff(), 1e-6f);
  EXPECT_THROW(ta::read_vertex_colours(dir.path() / "c.txt", 4), toonstage::ParseError);

  std::ofstream(dir.path() / "bad.txt") << "# comment\n0.1, 0.2, 0.3\n\n0.1 0.2 x\n";
  try {
    ta::read_vertex_colours(dir.path() / "bad.txt");
    FAIL();
  } catch (const toonstage::ParseError& e) {
    EXPECT_EQ(e.line().value_or(0), 4u) << e.what();
  }
  std::ofstream(dir.path() / "range.txt") << "0.1 0.2 1.5\n";
  EXPECT_THROW(ta::read_vertex_colours(dir.path() / "range.txt"), toonstage::ParseError);
  std::ofstream(dir.path() / "extra.txt") << "0.1 0.2 0.3 0.4\n";
  EXPECT_THROW(ta::read_vertex_colours(dir.path() / "extra.txt"), toonstage::ParseError);
  EXPECT_THROW(ta::read_vertex_colours(dir.path() / "none.txt"), toonstage::ParseError);
}
