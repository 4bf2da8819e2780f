// The C3D reader on the third-party files of tests/data (see its README).
#include "core/motion/c3d.hpp"

#include "tests/support/test_data.hpp"

#include <gtest/gtest.h>

using namespace toonstage;
using namespace toonstage::motion;

namespace {

std::optional<C3dFile> load(const std::string& rel) {
  auto f = test::shared_data_file(rel);
  if (!f) return std::nullopt;
  return read_c3d(*f);
}

}  // namespace

TEST(C3dData, EveryFileParsesAndAgreesWithItsParameters) {
  struct Expect {
    const char* file;
    int points;
    int frames;
    double rate;
  };
  const Expect files[] = {
      {"c3d/Vicon.c3d", 51, 580, 100.0},       {"c3d/Qualisys.c3d", 55, 340, 200.0},
      {"c3d-org/Dance.c3d", 40, 499, 65.0533}, {"c3d-org/Sample_Jump2.c3d", 51, 264, 120.0},
      {"c3d-org/Eb015pi.c3d", 26, 450, 50.0},  {"c3d-org/Eb015pr.c3d", 26, 450, 50.0},
      {"c3d-org/Eb015si.c3d", 26, 450, 50.0},  {"c3d-org/Eb015sr.c3d", 26, 450, 50.0},
      {"c3d-org/Eb015vi.c3d", 26, 450, 50.0},  {"c3d-org/Eb015vr.c3d", 26, 450, 50.0}};
  for (const auto& e : files) {
    const auto c = load(e.file);
    if (!c) GTEST_SKIP() << test::skip_reason();
    SCOPED_TRACE(e.file);
    EXPECT_EQ(c->point_count(), e.points);
    EXPECT_EQ(c->frame_count(), e.frames);
    EXPECT_NEAR(c->rate, e.rate, 1e-3);
    EXPECT_TRUE(c->warnings.empty());
    // Labels as many as POINT:USED, taken from POINT:LABELS in order.
    const auto* used = c->parameter("POINT", "USED");
    ASSERT_NE(used, nullptr);
    EXPECT_EQ(static_cast<int>(used->numbers.at(0)), c->point_count());
    const auto* labels = c->parameter("point", "labels");
    ASSERT_NE(labels, nullptr);
    for (int m = 0; m < c->point_count() && m < static_cast<int>(labels->strings.size()); ++m) {
      EXPECT_EQ(c->labels[static_cast<std::size_t>(m)],
                labels->strings[static_cast<std::size_t>(m)]);
    }
    EXPECT_EQ(c->units, "mm");
  }
}

TEST(C3dData, ViconValuesMatchEzc3d) {
  // Reference values from ezc3d's own test of this file (pyomeca/ezc3d test/test_ezc3d.cpp).
  const auto c = load("c3d/Vicon.c3d");
  if (!c) GTEST_SKIP() << test::skip_reason();
  EXPECT_FLOAT_EQ(static_cast<float>(c->point(0, 0).x()), 44.16278839111328f);
  EXPECT_FLOAT_EQ(static_cast<float>(c->point(579, 50).z()), 99.682586669921875f);
  double sum = 0.0;
  for (int t = 0; t < c->frame_count(); ++t) {
    for (int m = 0; m < c->point_count(); ++m) {
      if (c->valid(t, m)) sum += c->point(t, m).sum();
    }
  }
  EXPECT_NEAR(sum, 42506014.918278672, 1e-3);
  EXPECT_EQ(c->labels[0], "boite:gauche_ext");
  EXPECT_EQ(c->analog_per_frame, 760);
  EXPECT_DOUBLE_EQ(c->analog_rate, 2000.0);
  EXPECT_EQ(c->parameter("FORCE_PLATFORM", "USED")->numbers.at(0), 0.0);
  EXPECT_EQ(c->parameter("MANUFACTURER", "COMPANY")->strings.at(0), "Vicon");
}

TEST(C3dData, QualisysHeaderAndParameters) {
  const auto c = load("c3d/Qualisys.c3d");
  if (!c) GTEST_SKIP() << test::skip_reason();
  EXPECT_EQ(c->first_frame, 705);
  EXPECT_EQ(c->labels[0], "L_IAS");
  EXPECT_EQ(c->analog_per_frame, 690);
  EXPECT_EQ(c->parameter("FORCE_PLATFORM", "USED")->numbers.at(0), 2.0);
  EXPECT_EQ(c->parameter("FORCE_PLATFORM", "CORNERS")->numbers.size(), 24u);
  EXPECT_FLOAT_EQ(static_cast<float>(c->point_scale), -0.076232255f);
}

TEST(C3dData, SixEb015VariantsHoldTheSameMarkers) {
  const char* names[] = {"pr", "pi", "sr", "si", "vr", "vi"};
  std::vector<C3dFile> files;
  for (const char* n : names) {
    auto c = load(std::string("c3d-org/Eb015") + n + ".c3d");
    if (!c) GTEST_SKIP() << test::skip_reason();
    files.push_back(std::move(*c));
  }
  EXPECT_EQ(files[0].processor, C3dProcessor::kIntel);
  EXPECT_EQ(files[2].processor, C3dProcessor::kMips);
  EXPECT_EQ(files[4].processor, C3dProcessor::kDec);
  const C3dFile& ref = files[0];
  // The integer files are quantised to |POINT:SCALE| (1/12 mm here).
  const double quantum = std::abs(files[1].point_scale);
  EXPECT_NEAR(quantum, 1.0 / 12.0, 1e-6);
  for (std::size_t i = 1; i < files.size(); ++i) {
    const C3dFile& c = files[i];
    SCOPED_TRACE(names[i]);
    ASSERT_EQ(c.frame_count(), ref.frame_count());
    ASSERT_EQ(c.labels, ref.labels);
    EXPECT_EQ(c.valid, ref.valid);
    double worst = 0.0;
    for (int t = 0; t < c.frame_count(); ++t) {
      for (int m = 0; m < c.point_count(); ++m) {
        if (!ref.valid(t, m)) continue;
        worst = std::max(worst, (c.point(t, m) - ref.point(t, m)).cwiseAbs().maxCoeff());
      }
    }
    EXPECT_LE(worst, c.float_storage ? 1e-3 : quantum);
    EXPECT_LT((c.residuals - ref.residuals).cwiseAbs().maxCoeff(), quantum + 1e-4);
  }
}

TEST(C3dData, DanceParametersRunPastTheSectionsOwnBlockCount) {
  // Dance.c3d's parameter section says it is 3 blocks long (bytes 512..2048) but its entries run
  // to the data block the header names (block 8): the walk is bounded by the latter, and reads
  // the ANALOG group that sits past byte 2048.
  const auto f = test::shared_data_file("c3d-org/Dance.c3d");
  if (!f) GTEST_SKIP() << test::skip_reason();
  const C3dFile c = read_c3d(*f);
  const auto* used = c.parameter("ANALOG", "USED");
  ASSERT_NE(used, nullptr);
  EXPECT_GT(used->offset, 2048u);
  EXPECT_LT(used->offset, 7u * 512u);
  for (const auto& p : c.parameters) EXPECT_LT(p.offset, 7u * 512u) << p.group << ":" << p.name;
}
