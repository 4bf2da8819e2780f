#pragma once
// Synthetic captures of a calibration board with known intrinsics (calibration and CLI tests).
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <vector>

#include "core/appearance/calibration.hpp"

namespace toonstage::test {

// Synthetic captures of a flat board: the printed board image is warped by the homography
// K [r1 r2 t] A that a pinhole camera with known K sees, A mapping board pixels to metres.
inline std::vector<cv::Mat> synthetic_views(const appearance::BoardSpec& board,
                                            const cv::Matx33d& K, cv::Size size) {
  const int pps = 40, margin = 20;
  const cv::Mat printed = appearance::draw_board(board, pps, margin);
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

}  // namespace toonstage::test
