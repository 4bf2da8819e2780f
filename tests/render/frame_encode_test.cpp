#include "core/render/frame_encode.hpp"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "core/common/error.hpp"
#include "tests/support/test_data.hpp"

namespace tr = toonstage::render;

TEST(FrameEncode, RgbBufferPngAndJpegRoundTrip) {
  cv::Mat bgr(48, 64, CV_8UC3);
  cv::randu(bgr, 0, 255);
  bgr(cv::Rect(0, 0, 32, 24)).setTo(cv::Scalar(10, 20, 200));
  const auto rgb = tr::to_rgb_buffer(bgr);
  ASSERT_EQ(rgb.size(), 64u * 48u * 3u);
  EXPECT_EQ(rgb[0], 200);
  EXPECT_EQ(rgb[2], 10);
  const auto png = tr::encode_png(bgr);
  const cv::Mat back = cv::imdecode(png, cv::IMREAD_COLOR);
  EXPECT_EQ(cv::norm(back, bgr, cv::NORM_INF), 0.0);
  const auto jpg = tr::encode_jpeg(bgr, 90);
  const cv::Mat j = cv::imdecode(jpg, cv::IMREAD_COLOR);
  ASSERT_EQ(j.size(), bgr.size());
  EXPECT_LT(cv::norm(j(cv::Rect(4, 4, 20, 16)), bgr(cv::Rect(4, 4, 20, 16)), cv::NORM_INF), 20.0);
  toonstage::test::TempDir dir;
  tr::write_frame(bgr, dir.path() / "a.PNG");
  EXPECT_FALSE(cv::imread((dir.path() / "a.PNG").string()).empty());
  EXPECT_THROW(tr::write_frame(bgr, dir.path() / "a.gif"), toonstage::Error);
  EXPECT_THROW(tr::encode_jpeg(cv::Mat(), 80), toonstage::Error);
  EXPECT_THROW(tr::encode_jpeg(bgr, 0), toonstage::Error);
}
