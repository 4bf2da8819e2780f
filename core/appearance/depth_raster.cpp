#include "core/appearance/depth_raster.hpp"

#include <opencv2/core/utility.hpp>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <string>

#include "core/common/error.hpp"

namespace toonstage::appearance {

cv::Mat rasterise_depth(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const Camera& camera,
                        int width, int height, double near_z, surface::Closure closure) {
  if (width < 1 || height < 1 || width > 8192 || height > 8192)
    throw Error("rasterise_depth: size out of range");
  if (camera.width < 1 || camera.height < 1) throw Error("rasterise_depth: camera has no size");
  if (F.size() > 0 && (F.cols() != 3 || F.minCoeff() < 0 || F.maxCoeff() >= V.rows()))
    throw Error("rasterise_depth: F must be #F by 3 with indices below #V = " +
                std::to_string(V.rows()));
  cv::Mat depth(height, width, CV_32FC1, cv::Scalar(std::numeric_limits<float>::infinity()));
  if (V.rows() == 0 || F.rows() == 0) return depth;

  Eigen::MatrixXd uv;
  Eigen::VectorXd z;
  camera.project(V, uv, &z);
  // Camera pixels -> output pixels (pixel centres at integers in both).
  const double sx = static_cast<double>(width) / camera.width;
  const double sy = static_cast<double>(height) / camera.height;
  for (Eigen::Index i = 0; i < uv.rows(); ++i) {
    uv(i, 0) = (uv(i, 0) + 0.5) * sx - 0.5;
    uv(i, 1) = (uv(i, 1) + 0.5) * sy - 0.5;
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const int a = F(f, 0), b = F(f, 1), c = F(f, 2);
    if (!(z(a) > near_z && z(b) > near_z && z(c) > near_z)) continue;
    const double ax = uv(a, 0), ay = uv(a, 1), bx = uv(b, 0), by = uv(b, 1);
    const double cx = uv(c, 0), cy = uv(c, 1);
    const double area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
    if (!(std::abs(area) > 1e-12)) continue;  // degenerate or NaN
    // Image rows run down: a face counter-clockwise seen from outside has negative area here.
    if ((closure == surface::Closure::kOutward && area > 0) ||
        (closure == surface::Closure::kInward && area < 0))
      continue;
    const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({ax, bx, cx}))));
    const int x1 = std::min(width - 1, static_cast<int>(std::floor(std::max({ax, bx, cx}))));
    const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({ay, by, cy}))));
    const int y1 = std::min(height - 1, static_cast<int>(std::floor(std::max({ay, by, cy}))));
    if (x0 > x1 || y0 > y1) continue;  // covers no pixel centre
    // Perspective-correct depth: 1/z is affine in screen space.
    const double iza = 1.0 / z(a), izb = 1.0 / z(b), izc = 1.0 / z(c);
    const double inv_area = 1.0 / area;
    for (int y = y0; y <= y1; ++y) {
      float* row = depth.ptr<float>(y);
      for (int x = x0; x <= x1; ++x) {
        // Barycentrics from edge functions; inclusive on edges, so a closed mesh has no gaps.
        const double wa = ((bx - x) * (cy - y) - (by - y) * (cx - x)) * inv_area;
        const double wb = ((cx - x) * (ay - y) - (cy - y) * (ax - x)) * inv_area;
        const double wc = 1.0 - wa - wb;
        if (wa < -1e-9 || wb < -1e-9 || wc < -1e-9) continue;
        const float d = static_cast<float>(1.0 / (wa * iza + wb * izb + wc * izc));
        if (d < row[x]) row[x] = d;
      }
    }
  }
  return depth;
}

std::vector<cv::Mat> rasterise_depths(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                                      const std::vector<Camera>& cameras, double scale,
                                      double near_z, surface::Closure closure) {
  if (!(scale > 0 && scale <= 16)) throw Error("rasterise_depths: scale must be in (0, 16]");
  std::vector<cv::Mat> out(cameras.size());
  std::exception_ptr first_error;
  std::mutex error_mutex;
  cv::parallel_for_(
      cv::Range(0, static_cast<int>(cameras.size())),
      [&](const cv::Range& r) {
        for (int l = r.start; l < r.end; ++l) {
          const Camera& c = cameras[static_cast<std::size_t>(l)];
          try {
            out[static_cast<std::size_t>(l)] = rasterise_depth(
                V, F, c, std::max(1, static_cast<int>(std::lround(c.width * scale))),
                std::max(1, static_cast<int>(std::lround(c.height * scale))), near_z, closure);
          } catch (...) {
            std::lock_guard lock(error_mutex);
            if (!first_error) first_error = std::current_exception();
          }
        }
      },
      static_cast<double>(cameras.size()));
  if (first_error) std::rethrow_exception(first_error);
  return out;
}

}  // namespace toonstage::appearance
