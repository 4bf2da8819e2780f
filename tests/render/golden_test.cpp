// Golden-image comparison of the demo figure: the simulated performer, toon-shaded with the
// default toon map, beta 0.35 and outlines, from a fixed camera. A changed golden needs a reason
// in the commit message. Regenerate with TOONSTAGE_UPDATE_GOLDEN=1 (writes the PNG in the source
// tree) after checking the new image by eye.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdlib>

#include "core/render/frame_encode.hpp"
#include "core/render/toon_renderer.hpp"
#include "sim/performer/performer.hpp"
#include "tests/support/test_data.hpp"

namespace tr = toonstage::render;
namespace ta = toonstage::appearance;

TEST(Golden, PerformerToonFrame) {
  const auto golden = toonstage::test::source_dir() / "tests/render/golden/performer_toon.png";
  const auto performer = toonstage::sim::make_performer();
  const auto cam = ta::Camera::look_at("golden", 320, 240, 40.0, {1.2, 1.4, 2.6}, {0.0, 0.95, 0.0});
  tr::ToonRenderer r(320, 240);
  tr::ToonParams p;
  p.beta = 0.35;
  p.outline_width_px = 2.0;
  const cv::Mat img = r.render_toon(performer.mesh, cam, p);

  if (const char* u = std::getenv("TOONSTAGE_UPDATE_GOLDEN"); u && std::string(u) == "1") {
    tr::write_frame(img, golden);
    GTEST_SKIP() << "wrote " << golden;
  }
  const cv::Mat want = cv::imread(golden.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(want.empty()) << "missing golden " << golden
                             << " (run with TOONSTAGE_UPDATE_GOLDEN=1 to create it)";
  ASSERT_EQ(want.size(), img.size());
  cv::Mat diff, worst;
  cv::absdiff(img, want, diff);
  cv::Mat channels[3];
  cv::split(diff, channels);
  worst = cv::max(cv::max(channels[0], channels[1]), channels[2]);
  // Tolerance: rasterisation may differ by a pixel along edges between Mesa versions or GPUs,
  // so allow 1 % of the pixels to differ by more than 24 levels and a mean difference of 1.5.
  const double frac_bad = cv::countNonZero(worst > 24) / static_cast<double>(worst.total());
  const double mean = cv::mean(worst)[0];
  if (frac_bad >= 0.01 || mean >= 1.5) {
    const auto out = toonstage::test::binary_dir() / "performer_toon_actual.png";
    tr::write_frame(img, out);
    ADD_FAILURE() << "differs from the golden: " << frac_bad * 100 << " % pixels off, mean " << mean
                  << "; actual written to " << out;
  }
}
