#include "core/appearance/calibration.hpp"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/common/error.hpp"

namespace ta = toonstage::appearance;

namespace {

// Synthetic captures of a flat board: the printed board image is warped by the homography
// K [r1 r2 t] A that a pinhole camera with known K sees, A mapping board pixels to metres.
std::vector<cv::Mat> synthetic_views(const ta::BoardSpec& board, const cv::Matx33d& K,
                                     cv::Size size) {
  const int pps = 40, margin = 20;
  const cv::Mat printed = ta::draw_board(board, pps, margin);
  const double m_per_px = board.square / pps;
  // Board pixel centres are integers; the pattern starts at pixel edge margin - 0.5.
  const cv::Matx33d A(m_per_px, 0, -(margin - 0.5) * m_per_px, 0, m_per_px,
                      -(margin - 0.5) * m_per_px, 0, 0, 1);
  const double w = board.squares_x * board.square, h = board.squares_y * board.square;
  const cv::Vec3d tilts[] = {{0.0, 0.0, 0.0},    {0.6, 0.0, 0.0},   {-0.6, 0.1, 0.0},
                             {0.0, 0.6, 0.1},    {0.1, -0.6, -0.1}, {0.45, 0.45, 0.2},
                             {-0.45, -0.4, 0.3}, {0.4, -0.45, -0.3}};
  std::vector<cv::Mat> views;
  int i = 0;
  for (const auto& rv : tilts) {
    cv::Matx33d R;
    cv::Rodrigues(rv, R);
    // Centre the board in front of the camera, ~0.9 m away, slightly off-axis.
    const cv::Vec3d centre_board(w / 2, h / 2, 0);
    const cv::Vec3d t = cv::Vec3d(0.04 * ((i % 3) - 1), 0.03 * ((i % 2) * 2 - 1), 0.9 + 0.05 * i) -
                        R * centre_board;
    const cv::Matx33d Rt(R(0, 0), R(0, 1), t[0], R(1, 0), R(1, 1), t[1], R(2, 0), R(2, 1), t[2]);
    const cv::Matx33d H = K * Rt * A;
    cv::Mat view;
    cv::warpPerspective(printed, view, cv::Mat(H), size, cv::INTER_LINEAR, cv::BORDER_CONSTANT,
                        cv::Scalar(128));
    views.push_back(view);
    ++i;
  }
  return views;
}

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
