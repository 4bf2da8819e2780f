#pragma once
// A calibrated pinhole camera with OpenCV semantics, so that files written by OpenCV calibration
// tools (cv::calibrateCamera + cv::FileStorage) load unchanged and projections agree with
// cv::projectPoints.
//
// Conventions (OpenCV): world -> camera is X_c = R * X_w + t; camera axes x right, y down,
// z forward (into the scene); pixel (0, 0) is the centre of the top-left pixel. Distortion
// coefficients are (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1 s2 s3 s4 [tau_x tau_y]]]]) as in
// cv::projectPoints; an empty `dist` means none.
#include <opencv2/core.hpp>

#include <Eigen/Core>

#include <filesystem>
#include <string>
#include <vector>

namespace toonstage::appearance {

struct Camera {
  std::string name;
  int width = 0;  // image size in pixels
  int height = 0;
  cv::Matx33d K = cv::Matx33d::eye();  // intrinsics [fx s cx; 0 fy cy; 0 0 1]
  cv::Mat dist;                        // 1 x N CV_64F, N in {0, 4, 5, 8, 12, 14}
  cv::Matx33d R = cv::Matx33d::eye();  // world -> camera rotation
  cv::Vec3d t{0, 0, 0};                // world -> camera translation

  // A camera at `eye` looking at `target`, `up` roughly up in the image, vertical field of view
  // `fov_y_deg`, principal point at the image centre, square pixels, no distortion.
  static Camera look_at(std::string name, int width, int height, double fov_y_deg,
                        const cv::Vec3d& eye, const cv::Vec3d& target,
                        const cv::Vec3d& up = {0, 1, 0});

  // Camera centre in world coordinates (-R^T t).
  cv::Vec3d centre() const;
  // World point in camera coordinates.
  cv::Vec3d to_camera(const cv::Vec3d& X) const { return R * X + t; }
  bool has_distortion() const;
  // Distortion coefficients padded to 14 (zeros where absent).
  cv::Vec<double, 14> distortion14() const;

  // Pixel of a world point, exactly as cv::projectPoints (points behind the camera are projected
  // too, as OpenCV does; check to_camera(X)[2] > 0 when that matters).
  cv::Point2d project(const cv::Vec3d& X) const;
  // Batch form: V is #V by 3 world points; fills uv (#V by 2 pixels) and, if given, depth
  // (#V camera-space z).
  void project(const Eigen::MatrixXd& V, Eigen::MatrixXd& uv,
               Eigen::VectorXd* depth = nullptr) const;

  // Throws toonstage::Error if the camera is unusable (size, K, dist length, R not a rotation).
  void validate() const;
};

// Reads one camera from an OpenCV FileStorage file (YAML, XML or JSON by extension/content).
// Accepted keys (OpenCV's calibration sample and common stage tools):
//   image_width, image_height (or width/height), camera_matrix (or K / cameraMatrix),
//   distortion_coefficients (or dist_coeffs / distCoeffs / D), optional extrinsics as
//   R (3x3 matrix or 3x1 Rodrigues vector) or rvec, and t / tvec / T; optional name.
// Missing extrinsics mean the identity (camera at the world origin). Throws ParseError naming
// the file and, when the key is present, its line.
Camera load_camera(const std::filesystem::path& file);
// Writes the same keys (camera_matrix, distortion_coefficients, R, t, image_width, image_height,
// name) plus any extra scalar entries given in `extras` (e.g. avg_reprojection_error).
void save_camera(const Camera& camera, const std::filesystem::path& file,
                 const std::vector<std::pair<std::string, double>>& extras = {});

}  // namespace toonstage::appearance
