#pragma once
// Intrinsic calibration from chessboard or ChArUco captures (OpenCV calib3d + aruco), producing
// an appearance::Camera for save_camera(). Used by `toonstage calibrate`.
#include <opencv2/core.hpp>

#include <optional>
#include <string>
#include <vector>

#include "core/appearance/camera.hpp"

namespace toonstage::appearance {

struct BoardSpec {
  enum class Kind { kChessboard, kCharuco };
  Kind kind = Kind::kChessboard;
  // Squares across and down (a chessboard of 10 x 7 squares has 9 x 6 inner corners).
  int squares_x = 10;
  int squares_y = 7;
  double square = 0.04;                     // square side, metres
  double marker = 0.03;                     // ChArUco marker side, metres (< square)
  std::string dictionary = "DICT_5X5_100";  // ChArUco: an OpenCV predefined dictionary name
};

// Throws toonstage::Error for a board that cannot be used (too few squares, marker >= square,
// unknown dictionary, dictionary too small for the board).
void validate(const BoardSpec& board);

// Detected board corners of one image: image points and their board (object) points, z = 0.
struct BoardView {
  std::vector<cv::Point2f> image_points;
  std::vector<cv::Point3f> object_points;
};
// Empty optional when the board is not found (chessboard: all inner corners; ChArUco: at least
// 6 corners).
std::optional<BoardView> detect_board(const cv::Mat& image, const BoardSpec& board);

// A printable image of the board, `pixels_per_square` per square plus a white margin.
cv::Mat draw_board(const BoardSpec& board, int pixels_per_square, int margin_px);

struct CalibrationOptions {
  bool fix_principal_point = false;
  bool zero_tangential = false;
  bool fix_k3 = false;          // estimate k1, k2 (and p1, p2) only: safer with few views
  bool rational_model = false;  // k4..k6
  int min_views = 4;
};

struct CalibrationResult {
  Camera camera;                 // K, dist, size; extrinsics identity
  double rms = 0.0;              // overall RMS reprojection error, pixels
  std::vector<double> view_rms;  // per used view
  std::vector<int> used;         // indices of the images where the board was found
  std::vector<int> rejected;     // ... and where it was not
};

// Calibrates from the images (all the same size). Throws toonstage::Error when fewer than
// options.min_views views show the board or the images differ in size.
CalibrationResult calibrate_camera(const std::vector<cv::Mat>& images, const BoardSpec& board,
                                   const CalibrationOptions& options = {},
                                   const std::string& camera_name = "camera");

}  // namespace toonstage::appearance
