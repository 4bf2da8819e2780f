#include "core/appearance/calibration.hpp"

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <map>

#include "core/common/error.hpp"
#include "core/common/log.hpp"

namespace toonstage::appearance {

namespace {

int dictionary_id(const std::string& name) {
  static const std::map<std::string, int> ids = {
      {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
      {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
      {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
      {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
      {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
      {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
      {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
      {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
      {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
      {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
      {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
      {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
      {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
      {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
      {"DICT_7X7_250", cv::aruco::DICT_7X7_250},
      {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
      {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
  };
  auto it = ids.find(name);
  if (it == ids.end()) throw Error("calibrate: unknown ArUco dictionary '" + name + "'");
  return it->second;
}

cv::Ptr<cv::aruco::CharucoBoard> charuco_board(const BoardSpec& b) {
  auto dict = cv::aruco::getPredefinedDictionary(dictionary_id(b.dictionary));
  return cv::aruco::CharucoBoard::create(b.squares_x, b.squares_y, static_cast<float>(b.square),
                                         static_cast<float>(b.marker), dict);
}

cv::Mat to_gray(const cv::Mat& image) {
  if (image.empty()) return {};
  if (image.depth() != CV_8U) throw Error("calibrate: images must be 8-bit");
  cv::Mat gray;
  if (image.channels() == 3)
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 4)
    cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  else
    gray = image;
  return gray;
}

}  // namespace

void validate(const BoardSpec& b) {
  if (b.squares_x < 3 || b.squares_y < 3 || b.squares_x > 100 || b.squares_y > 100)
    throw Error("calibrate: the board needs 3..100 squares each way");
  if (!(b.square > 0)) throw Error("calibrate: square size must be > 0");
  if (b.kind == BoardSpec::Kind::kCharuco) {
    if (!(b.marker > 0 && b.marker < b.square))
      throw Error("calibrate: ChArUco marker size must be in (0, square size)");
    const auto dict = cv::aruco::getPredefinedDictionary(dictionary_id(b.dictionary));
    const int needed = b.squares_x * b.squares_y / 2;
    if (dict->bytesList.rows < needed)
      throw Error("calibrate: dictionary " + b.dictionary + " has " +
                  std::to_string(dict->bytesList.rows) + " markers, the board needs " +
                  std::to_string(needed));
  }
}

std::optional<BoardView> detect_board(const cv::Mat& image, const BoardSpec& board) {
  validate(board);
  const cv::Mat gray = to_gray(image);
  if (gray.empty()) return std::nullopt;
  BoardView view;
  if (board.kind == BoardSpec::Kind::kChessboard) {
    const cv::Size inner(board.squares_x - 1, board.squares_y - 1);
    std::vector<cv::Point2f> corners;
    // The classic detector with a fast pre-check rejects board-less frames in milliseconds
    // (the sector-based one takes seconds per frame); sub-pixel refinement restores accuracy.
    if (!cv::findChessboardCorners(
            gray, inner, corners,
            cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK))
      return std::nullopt;
    cv::cornerSubPix(gray, corners, cv::Size(8, 8), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 40, 0.01));
    view.image_points = corners;
    for (int y = 0; y < inner.height; ++y)
      for (int x = 0; x < inner.width; ++x)
        view.object_points.emplace_back(static_cast<float>((x + 1) * board.square),
                                        static_cast<float>((y + 1) * board.square), 0.f);
    return view;
  }
  const auto cb = charuco_board(board);
  std::vector<std::vector<cv::Point2f>> marker_corners;
  std::vector<int> marker_ids;
  cv::aruco::detectMarkers(gray, cb->dictionary, marker_corners, marker_ids);
  if (marker_ids.size() < 2) return std::nullopt;
  std::vector<cv::Point2f> corners;
  std::vector<int> ids;
  cv::aruco::interpolateCornersCharuco(marker_corners, marker_ids, gray, cb, corners, ids);
  if (ids.size() < 6) return std::nullopt;
  for (std::size_t i = 0; i < ids.size(); ++i) {
    view.image_points.push_back(corners[i]);
    view.object_points.push_back(cb->chessboardCorners[static_cast<std::size_t>(ids[i])]);
  }
  return view;
}

cv::Mat draw_board(const BoardSpec& board, int pixels_per_square, int margin_px) {
  validate(board);
  if (pixels_per_square < 8 || margin_px < 0) throw Error("calibrate: board image too small");
  const cv::Size size(board.squares_x * pixels_per_square + 2 * margin_px,
                      board.squares_y * pixels_per_square + 2 * margin_px);
  cv::Mat img;
  if (board.kind == BoardSpec::Kind::kCharuco) {
    charuco_board(board)->draw(size, img, margin_px, 1);
    return img;
  }
  img = cv::Mat(size, CV_8UC1, cv::Scalar(255));
  for (int y = 0; y < board.squares_y; ++y)
    for (int x = 0; x < board.squares_x; ++x)
      if ((x + y) % 2 == 0)
        img(cv::Rect(margin_px + x * pixels_per_square, margin_px + y * pixels_per_square,
                     pixels_per_square, pixels_per_square))
            .setTo(0);
  return img;
}

CalibrationResult calibrate_camera(const std::vector<cv::Mat>& images, const BoardSpec& board,
                                   const CalibrationOptions& options,
                                   const std::string& camera_name) {
  validate(board);
  CalibrationResult result;
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
  cv::Size size;
  auto logger = log::get("calibrate");
  for (std::size_t i = 0; i < images.size(); ++i) {
    const cv::Mat& im = images[i];
    if (im.empty()) {
      result.rejected.push_back(static_cast<int>(i));
      continue;
    }
    if (size.area() == 0) size = im.size();
    if (im.size() != size)
      throw Error("calibrate: image " + std::to_string(i) + " is " + std::to_string(im.cols) + "x" +
                  std::to_string(im.rows) + ", the first is " + std::to_string(size.width) + "x" +
                  std::to_string(size.height));
    auto view = detect_board(im, board);
    if (!view) {
      logger->info("image {}: board not found", i);
      result.rejected.push_back(static_cast<int>(i));
      continue;
    }
    object_points.push_back(std::move(view->object_points));
    image_points.push_back(std::move(view->image_points));
    result.used.push_back(static_cast<int>(i));
  }
  if (static_cast<int>(result.used.size()) < std::max(options.min_views, 1))
    throw Error("calibrate: the board was found in " + std::to_string(result.used.size()) + " of " +
                std::to_string(images.size()) + " images; at least " +
                std::to_string(options.min_views) + " are needed");
  int flags = 0;
  if (options.fix_principal_point) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  if (options.zero_tangential) flags |= cv::CALIB_ZERO_TANGENT_DIST;
  if (options.fix_k3) flags |= cv::CALIB_FIX_K3;
  if (options.rational_model) flags |= cv::CALIB_RATIONAL_MODEL;
  cv::Mat K, dist;
  std::vector<cv::Mat> rvecs, tvecs;
  result.rms = cv::calibrateCamera(object_points, image_points, size, K, dist, rvecs, tvecs, flags);
  for (std::size_t v = 0; v < object_points.size(); ++v) {
    std::vector<cv::Point2f> proj;
    cv::projectPoints(object_points[v], rvecs[v], tvecs[v], K, dist, proj);
    double s = 0;
    for (std::size_t j = 0; j < proj.size(); ++j) {
      const cv::Point2f d = proj[j] - image_points[v][j];
      s += d.dot(d);
    }
    result.view_rms.push_back(std::sqrt(s / static_cast<double>(proj.size())));
  }
  Camera& c = result.camera;
  c.name = camera_name;
  c.width = size.width;
  c.height = size.height;
  c.K = cv::Matx33d(K.ptr<double>());
  c.dist = dist.reshape(1, 1).clone();
  return result;
}

}  // namespace toonstage::appearance
