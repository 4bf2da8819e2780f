#include "core/appearance/calibration.hpp"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/common/error.hpp"
#include "tests/appearance/synthetic_board.hpp"

namespace ta = toonstage::appearance;

namespace {

using toonstage::test::synthetic_views;

const cv::Matx33d kK(620.0, 0, 322.0, 0, 615.0, 236.0, 0, 0, 1);

}  // namespace

TEST(Calibration, ChessboardRecoversKnownIntrinsics) {
  ta::BoardSpec board;
  board.squares_x = 9;
  board.squares_y = 7;
  board.square = 0.03;
  const auto views = synthetic_views(board, kK, {640, 480});
  ta::CalibrationOptions opt;
  opt.fix_k3 = true;
  const auto r = ta::calibrate_camera(views, board, opt, "synthetic");
  EXPECT_EQ(r.used.size(), views.size());
  EXPECT_LT(r.rms, 0.5);
  EXPECT_NEAR(r.camera.K(0, 0), kK(0, 0), 0.01 * kK(0, 0));
  EXPECT_NEAR(r.camera.K(1, 1), kK(1, 1), 0.01 * kK(1, 1));
  EXPECT_NEAR(r.camera.K(0, 2), kK(0, 2), 5.0);  // the principal point is the weakest
  EXPECT_NEAR(r.camera.K(1, 2), kK(1, 2), 5.0);
  EXPECT_EQ(r.camera.width, 640);
  EXPECT_NO_THROW(r.camera.validate());
}

TEST(Calibration, CharucoRecoversKnownIntrinsics) {
  ta::BoardSpec board;
  board.kind = ta::BoardSpec::Kind::kCharuco;
  board.squares_x = 8;
  board.squares_y = 6;
  // Marker margins of a whole number of printed pixels (OpenCV's drawing rounds them down).
  board.square = 0.04;
  board.marker = 0.03;
  const auto views = synthetic_views(board, kK, {640, 480});
  ta::CalibrationOptions opt;
  opt.fix_k3 = true;
  const auto r = ta::calibrate_camera(views, board, opt);
  EXPECT_GE(r.used.size(), 6u);
  EXPECT_LT(r.rms, 0.7);
  EXPECT_NEAR(r.camera.K(0, 0), kK(0, 0), 0.015 * kK(0, 0));
  EXPECT_NEAR(r.camera.K(1, 1), kK(1, 1), 0.015 * kK(1, 1));
}

TEST(Calibration, TooFewViewsOrBadBoardIsAnError) {
  ta::BoardSpec board;
  std::vector<cv::Mat> blank(5, cv::Mat(480, 640, CV_8UC1, cv::Scalar(128)));
  EXPECT_THROW(ta::calibrate_camera(blank, board), toonstage::Error);
  board.squares_x = 2;
  EXPECT_THROW(ta::validate(board), toonstage::Error);
  board = {};
  board.kind = ta::BoardSpec::Kind::kCharuco;
  board.marker = board.square;
  EXPECT_THROW(ta::validate(board), toonstage::Error);
  board.marker = 0.5 * board.square;
  board.dictionary = "DICT_NOPE";
  EXPECT_THROW(ta::validate(board), toonstage::Error);
  board.dictionary = "DICT_4X4_50";
  board.squares_x = board.squares_y = 20;  // needs 200 markers
  EXPECT_THROW(ta::validate(board), toonstage::Error);
}
