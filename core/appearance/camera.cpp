#include "core/appearance/camera.hpp"

#include <opencv2/calib3d.hpp>

#include <cmath>
#include <fstream>
#include <sstream>

#include "core/common/error.hpp"

namespace toonstage::appearance {

namespace {

// OpenCV's FileStorage reports no line for a semantic problem (wrong shape, missing key), so the
// loader finds the key's line itself to make the error point somewhere useful.
std::size_t line_of_key(const std::filesystem::path& file, const std::string& key) {
  std::ifstream in(file);
  std::string line;
  for (std::size_t n = 1; std::getline(in, line); ++n) {
    const auto p = line.find_first_not_of(" \t");
    if (p == std::string::npos) continue;
    const std::string_view s(line.c_str() + p);
    if (s.starts_with(key + ":") || s.starts_with(key + " :") || s.starts_with("<" + key) ||
        s.starts_with("\"" + key + "\"")) {
      return n;
    }
  }
  return 0;
}

[[noreturn]] void fail(const std::filesystem::path& file, const std::string& key,
                       const std::string& message) {
  const std::size_t line = key.empty() ? 0 : line_of_key(file, key);
  if (line > 0) throw ParseError(file.string(), ParseError::AtLine{line}, message);
  throw ParseError(file.string(), message);
}

// The first present key of `names`, or an empty node.
std::pair<cv::FileNode, std::string> first_of(const cv::FileStorage& fs,
                                              std::initializer_list<const char*> names) {
  for (const char* n : names) {
    cv::FileNode node = fs[n];
    if (!node.empty() && !node.isNone()) return {node, n};
  }
  return {cv::FileNode(), ""};
}

cv::Mat read_matrix(const std::filesystem::path& file, const cv::FileNode& node,
                    const std::string& key) {
  cv::Mat m;
  try {
    if (node.isMap()) {
      node >> m;  // !!opencv-matrix
    } else if (node.isSeq()) {
      std::vector<double> values;
      node >> values;
      m = cv::Mat(values, true).reshape(1, 1);
    } else {
      fail(file, key, "key '" + key + "' is not a matrix or a list of numbers");
    }
  } catch (const cv::Exception& e) {
    fail(file, key, "key '" + key + "': " + e.msg);
  }
  if (m.empty()) fail(file, key, "key '" + key + "' is empty");
  if (m.channels() != 1) fail(file, key, "key '" + key + "' must be a single-channel matrix");
  m.convertTo(m, CV_64F);
  for (int i = 0; i < m.rows; ++i)
    for (int j = 0; j < m.cols; ++j)
      if (!std::isfinite(m.at<double>(i, j)))
        fail(file, key, "key '" + key + "' has a non-finite value");
  return m;
}

int read_int(const std::filesystem::path& file, const cv::FileStorage& fs,
             std::initializer_list<const char*> names, int fallback) {
  auto [node, key] = first_of(fs, names);
  if (key.empty()) return fallback;
  if (!node.isInt() && !node.isReal()) fail(file, key, "key '" + key + "' must be a number");
  const double v = node.real();
  if (v != std::floor(v) || v < 1 || v > 1 << 16)
    fail(file, key,
         "key '" + key + "' must be a positive integer (pixels), got " + std::to_string(v));
  return static_cast<int>(v);
}

}  // namespace

Camera Camera::look_at(std::string name, int width, int height, double fov_y_deg,
                       const cv::Vec3d& eye, const cv::Vec3d& target, const cv::Vec3d& up) {
  Camera c;
  c.name = std::move(name);
  c.width = width;
  c.height = height;
  const double f = 0.5 * height / std::tan(0.5 * fov_y_deg * CV_PI / 180.0);
  c.K = cv::Matx33d(f, 0, 0.5 * (width - 1), 0, f, 0.5 * (height - 1), 0, 0, 1);
  cv::Vec3d z = target - eye;
  if (cv::norm(z) == 0) throw Error("Camera::look_at: eye and target coincide");
  z /= cv::norm(z);
  cv::Vec3d x = z.cross(up);  // right (y down, z forward: x = z x up)
  if (cv::norm(x) < 1e-12) throw Error("Camera::look_at: up is parallel to the viewing direction");
  x /= cv::norm(x);
  const cv::Vec3d y = z.cross(x);  // down
  c.R = cv::Matx33d(x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2]);
  c.t = -(c.R * eye);
  return c;
}

cv::Vec3d Camera::centre() const {
  return -(R.t() * t);
}

bool Camera::has_distortion() const {
  if (dist.empty()) return false;
  return cv::countNonZero(dist.reshape(1) != 0) > 0;
}

cv::Vec<double, 14> Camera::distortion14() const {
  cv::Vec<double, 14> d = cv::Vec<double, 14>::all(0.0);
  if (dist.empty()) return d;
  cv::Mat flat;
  dist.reshape(1, 1).convertTo(flat, CV_64F);
  for (int i = 0; i < std::min(flat.cols, 14); ++i) d[i] = flat.at<double>(0, i);
  return d;
}

namespace {

struct Projector {
  double fx, fy, cx, cy;
  cv::Vec<double, 14> d;
  bool distorted;
  bool tilted;
  cv::Matx33d R;
  cv::Vec3d t;

  explicit Projector(const Camera& c)
      : fx(c.K(0, 0)),
        fy(c.K(1, 1)),
        cx(c.K(0, 2)),
        cy(c.K(1, 2)),
        d(c.distortion14()),
        distorted(c.has_distortion()),
        tilted(d[12] != 0 || d[13] != 0),
        R(c.R),
        t(c.t) {}

  // Same steps as OpenCV's projectPoints (skew K(0,1) is ignored there too).
  cv::Point2d operator()(const cv::Vec3d& X, double* depth) const {
    const cv::Vec3d Y = R * X + t;
    if (depth) *depth = Y[2];
    const double iz = Y[2] != 0 ? 1.0 / Y[2] : 1.0;
    double x = Y[0] * iz, y = Y[1] * iz;
    if (distorted) {
      const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
      const double radial =
          (1 + d[0] * r2 + d[1] * r4 + d[4] * r6) / (1 + d[5] * r2 + d[6] * r4 + d[7] * r6);
      const double xd =
          x * radial + 2 * d[2] * x * y + d[3] * (r2 + 2 * x * x) + d[8] * r2 + d[9] * r4;
      const double yd =
          y * radial + d[2] * (r2 + 2 * y * y) + 2 * d[3] * x * y + d[10] * r2 + d[11] * r4;
      x = xd;
      y = yd;
    }
    return {fx * x + cx, fy * y + cy};
  }
};

}  // namespace

cv::Point2d Camera::project(const cv::Vec3d& X) const {
  const Projector p(*this);
  if (p.tilted) {  // rare (Scheimpflug optics): let OpenCV do the tilt model
    std::vector<cv::Point3d> in{cv::Point3d(X[0], X[1], X[2])};
    std::vector<cv::Point2d> out;
    cv::Vec3d rvec;
    cv::Rodrigues(R, rvec);
    cv::projectPoints(in, rvec, t, K, dist, out);
    return out[0];
  }
  return p(X, nullptr);
}

void Camera::project(const Eigen::MatrixXd& V, Eigen::MatrixXd& uv, Eigen::VectorXd* depth) const {
  uv.resize(V.rows(), 2);
  if (depth) depth->resize(V.rows());
  const Projector p(*this);
  if (p.tilted) {
    std::vector<cv::Point3d> in(static_cast<std::size_t>(V.rows()));
    for (Eigen::Index i = 0; i < V.rows(); ++i) in[i] = {V(i, 0), V(i, 1), V(i, 2)};
    std::vector<cv::Point2d> out;
    cv::Vec3d rvec;
    cv::Rodrigues(R, rvec);
    cv::projectPoints(in, rvec, t, K, dist, out);
    for (Eigen::Index i = 0; i < V.rows(); ++i) {
      uv(i, 0) = out[i].x;
      uv(i, 1) = out[i].y;
      if (depth) (*depth)(i) = to_camera({V(i, 0), V(i, 1), V(i, 2)})[2];
    }
    return;
  }
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    double z = 0;
    const cv::Point2d q = p({V(i, 0), V(i, 1), V(i, 2)}, &z);
    uv(i, 0) = q.x;
    uv(i, 1) = q.y;
    if (depth) (*depth)(i) = z;
  }
}

void Camera::validate() const {
  const std::string who = "camera '" + name + "': ";
  if (width < 1 || height < 1 || width > 1 << 16 || height > 1 << 16)
    throw Error(who + "image size " + std::to_string(width) + "x" + std::to_string(height) +
                " is not usable");
  if (!(K(0, 0) > 0) || !(K(1, 1) > 0) || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1)
    throw Error(who + "camera matrix must be [fx s cx; 0 fy cy; 0 0 1] with fx, fy > 0");
  if (!dist.empty()) {
    const int n = static_cast<int>(dist.total());
    if ((dist.rows != 1 && dist.cols != 1) || (n != 4 && n != 5 && n != 8 && n != 12 && n != 14))
      throw Error(who + "distortion must have 4, 5, 8, 12 or 14 coefficients, got " +
                  std::to_string(n));
  }
  const cv::Matx33d I = R * R.t();
  if (cv::norm(I - cv::Matx33d::eye()) > 1e-6 || cv::determinant(R) < 0)
    throw Error(who + "R is not a rotation matrix");
}

Camera load_camera(const std::filesystem::path& file) {
  if (!std::filesystem::exists(file)) throw ParseError(file.string(), "no such file");
  cv::FileStorage fs;
  try {
    if (!fs.open(file.string(), cv::FileStorage::READ))
      throw ParseError(file.string(), "not an OpenCV FileStorage file (YAML, XML or JSON)");
  } catch (const cv::Exception& e) {
    // OpenCV's parser message carries the line ("... (line N)") where it knows it.
    throw ParseError(file.string(), "not a readable OpenCV FileStorage file: " + e.msg);
  }
  Camera c;
  c.name = file.stem().string();
  if (auto n = fs["name"]; n.isString()) c.name = n.string();

  auto [k_node, k_key] = first_of(fs, {"camera_matrix", "K", "cameraMatrix", "intrinsics"});
  if (k_key.empty()) fail(file, "", "no camera matrix (key camera_matrix, K or cameraMatrix)");
  cv::Mat K = read_matrix(file, k_node, k_key);
  if (K.total() != 9) fail(file, k_key, "key '" + k_key + "' must be a 3x3 matrix");
  K = K.reshape(1, 3);
  c.K = cv::Matx33d(K.ptr<double>());

  auto [d_node, d_key] =
      first_of(fs, {"distortion_coefficients", "dist_coeffs", "distCoeffs", "distortion", "D"});
  if (!d_key.empty()) {
    cv::Mat d = read_matrix(file, d_node, d_key);
    c.dist = d.reshape(1, 1).clone();
  }

  c.width = read_int(file, fs, {"image_width", "width"}, 0);
  c.height = read_int(file, fs, {"image_height", "height"}, 0);
  if (c.width == 0 || c.height == 0) {
    auto [s_node, s_key] = first_of(fs, {"image_size", "imageSize"});
    if (s_key.empty()) fail(file, "", "no image size (keys image_width and image_height)");
    cv::Mat s = read_matrix(file, s_node, s_key);
    if (s.total() != 2) fail(file, s_key, "key '" + s_key + "' must be [width, height]");
    c.width = static_cast<int>(s.at<double>(0));
    c.height = static_cast<int>(s.at<double>(1));
  }

  auto [r_node, r_key] = first_of(fs, {"R", "rotation", "rvec"});
  if (!r_key.empty()) {
    cv::Mat r = read_matrix(file, r_node, r_key);
    if (r.total() == 3) {
      cv::Mat Rm;
      cv::Rodrigues(r.reshape(1, 3), Rm);
      c.R = cv::Matx33d(Rm.ptr<double>());
    } else if (r.total() == 9) {
      c.R = cv::Matx33d(r.reshape(1, 3).ptr<double>());
    } else {
      fail(file, r_key, "key '" + r_key + "' must be a 3x3 rotation or a 3-vector (Rodrigues)");
    }
  }
  auto [t_node, t_key] = first_of(fs, {"t", "tvec", "T", "translation"});
  if (!t_key.empty()) {
    cv::Mat t = read_matrix(file, t_node, t_key);
    if (t.total() != 3) fail(file, t_key, "key '" + t_key + "' must be a 3-vector");
    c.t = cv::Vec3d(t.ptr<double>());
  }
  try {
    c.validate();
  } catch (const ParseError&) {
    throw;
  } catch (const Error& e) {
    throw ParseError(file.string(), e.what());
  }
  return c;
}

void save_camera(const Camera& camera, const std::filesystem::path& file,
                 const std::vector<std::pair<std::string, double>>& extras) {
  camera.validate();
  cv::FileStorage fs;
  if (!fs.open(file.string(), cv::FileStorage::WRITE))
    throw Error("cannot write camera file " + file.string());
  fs << "name" << camera.name;
  fs << "image_width" << camera.width;
  fs << "image_height" << camera.height;
  fs << "camera_matrix" << cv::Mat(camera.K);
  fs << "distortion_coefficients"
     << (camera.dist.empty() ? cv::Mat::zeros(1, 5, CV_64F) : camera.dist.reshape(1, 1));
  fs << "R" << cv::Mat(camera.R);
  fs << "t" << cv::Mat(camera.t);
  for (const auto& [k, v] : extras) fs << k << v;
}

}  // namespace toonstage::appearance
