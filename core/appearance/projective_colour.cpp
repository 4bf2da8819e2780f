#include "core/appearance/projective_colour.hpp"

#include <array>
#include <cmath>

#include "core/common/error.hpp"

namespace toonstage::appearance {

namespace {

const std::array<float, 256>& srgb_to_linear_lut() {
  static const std::array<float, 256> lut = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) {
      const double s = i / 255.0;
      t[i] = static_cast<float>(s <= 0.04045 ? s / 12.92 : std::pow((s + 0.055) / 1.055, 2.4));
    }
    return t;
  }();
  return lut;
}

const std::array<float, 256>& identity_lut() {
  static const std::array<float, 256> lut = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[i] = static_cast<float>(i / 255.0);
    return t;
  }();
  return lut;
}

void validate(const ProjectiveColourParams& p) {
  if (!(p.min_facing >= 0 && p.min_facing < 1))
    throw Error("projective colour: min_facing must be in [0, 1)");
  if (!(p.depth_tolerance_abs >= 0) || !(p.depth_tolerance_rel >= 0))
    throw Error("projective colour: depth tolerances must be >= 0");
  if (!(p.reference_distance > 0)) throw Error("projective colour: reference_distance must be > 0");
}

// Per-camera constants, checked once per frame.
struct View {
  const CameraObservation* obs;
  cv::Vec3d centre;
  double depth_sx, depth_sy;  // camera pixel -> depth-map pixel scale
  double focal;               // mean focal length in camera pixels
  int channels;
};

}  // namespace

ProjectionStats project_colours(const Eigen::MatrixXd& V, const Eigen::MatrixXd& N,
                                std::span<const CameraObservation> views,
                                const ProjectiveColourParams& params, Eigen::MatrixXf& weights,
                                Eigen::MatrixXf& colours) {
  validate(params);
  const Eigen::Index nv = V.rows();
  if ((nv > 0 && V.cols() != 3) || N.rows() != nv || (nv > 0 && N.cols() != 3))
    throw Error("projective colour: V and N must both be #V by 3");
  const int k = static_cast<int>(views.size());
  weights.setZero(nv, k);
  colours.setZero(nv, 3);
  ProjectionStats stats;

  std::vector<View> active;
  for (const auto& o : views) {
    if (o.image.empty()) {
      active.push_back({&o, {}, 0, 0, 0, 0});
      continue;
    }
    if (!o.camera) throw Error("projective colour: observation without a camera");
    const Camera& c = *o.camera;
    if (o.image.depth() != CV_8U || (o.image.channels() != 3 && o.image.channels() != 1))
      throw Error("projective colour: camera '" + c.name + "' frame must be CV_8UC3 or CV_8UC1");
    if (o.image.cols != c.width || o.image.rows != c.height)
      throw Error("projective colour: camera '" + c.name + "' frame is " +
                  std::to_string(o.image.cols) + "x" + std::to_string(o.image.rows) +
                  ", calibration says " + std::to_string(c.width) + "x" + std::to_string(c.height));
    if (o.depth.empty() || o.depth.type() != CV_32FC1)
      throw Error("projective colour: camera '" + c.name +
                  "' needs a CV_32FC1 depth map (render_depth) for visibility");
    if (!o.mask.empty() && (o.mask.type() != CV_8UC1 || o.mask.size() != o.image.size()))
      throw Error("projective colour: camera '" + c.name + "' mask must be CV_8UC1 at frame size");
    active.push_back({&o, c.centre(), static_cast<double>(o.depth.cols) / c.width,
                      static_cast<double>(o.depth.rows) / c.height, 0.5 * (c.K(0, 0) + c.K(1, 1)),
                      o.image.channels()});
    ++stats.cameras_used;
  }
  if (stats.cameras_used == 0 || nv == 0) return stats;

  const auto& lut = params.srgb_frames ? srgb_to_linear_lut() : identity_lut();
  Eigen::MatrixXd uv;
  Eigen::VectorXd z;
  Eigen::MatrixXf samples(nv, 3 * k);  // colour each camera saw, valid where weight > 0
  for (int l = 0; l < k; ++l) {
    const View& view = active[static_cast<std::size_t>(l)];
    if (view.obs->image.empty()) continue;
    const CameraObservation& o = *view.obs;
    const Camera& cam = *o.camera;
    cam.project(V, uv, &z);
    const int W = o.image.cols, H = o.image.rows;
    const int DW = o.depth.cols, DH = o.depth.rows;
    for (Eigen::Index i = 0; i < nv; ++i) {
      if (!(z(i) > 0)) continue;
      const cv::Vec3d v(V(i, 0), V(i, 1), V(i, 2));
      cv::Vec3d e = view.centre - v;
      const double dist = cv::norm(e);
      if (!(dist > 0)) continue;
      e /= dist;
      const double facing = N(i, 0) * e[0] + N(i, 1) * e[1] + N(i, 2) * e[2];
      if (!(facing > params.min_facing)) continue;  // back-facing or grazing: chi = 0
      const double u = uv(i, 0), w = uv(i, 1);
      if (!(u >= 0 && w >= 0 && u <= W - 1 && w <= H - 1)) {
        ++stats.outside_views;
        continue;
      }
      // Depth test against the rendered map: the nearest surface over the 2x2 taps around the
      // vertex (conservative at occlusion boundaries).
      const double du = (u + 0.5) * view.depth_sx - 0.5, dv = (w + 0.5) * view.depth_sy - 0.5;
      const int dx0 = std::clamp(static_cast<int>(std::floor(du)), 0, DW - 1);
      const int dy0 = std::clamp(static_cast<int>(std::floor(dv)), 0, DH - 1);
      const int dx1 = std::min(dx0 + 1, DW - 1), dy1 = std::min(dy0 + 1, DH - 1);
      const float* r0 = o.depth.ptr<float>(dy0);
      const float* r1 = o.depth.ptr<float>(dy1);
      const double dmin = std::min(std::min(r0[dx0], r0[dx1]), std::min(r1[dx0], r1[dx1]));
      const double footprint = z(i) / (view.focal * std::min(view.depth_sx, view.depth_sy));
      const double slope = std::sqrt(std::max(0.0, 1 - facing * facing)) / facing;
      const double tol =
          params.depth_tolerance_abs + params.depth_tolerance_rel * z(i) + 1.5 * footprint * slope;
      if (!std::isfinite(dmin) || z(i) > dmin + tol) {
        ++stats.occluded_views;
        continue;
      }
      // Bilinear colour; every tap must be on the matted foreground where a mask exists.
      const int x0 = std::min(static_cast<int>(u), W - 2 < 0 ? 0 : W - 2);
      const int y0 = std::min(static_cast<int>(w), H - 2 < 0 ? 0 : H - 2);
      const int x1 = std::min(x0 + 1, W - 1), y1 = std::min(y0 + 1, H - 1);
      if (!o.mask.empty() && !(o.mask.at<uchar>(y0, x0) && o.mask.at<uchar>(y0, x1) &&
                               o.mask.at<uchar>(y1, x0) && o.mask.at<uchar>(y1, x1))) {
        ++stats.outside_views;
        continue;
      }
      const float fx = static_cast<float>(u - x0), fy = static_cast<float>(w - y0);
      const float w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy,
                  w11 = fx * fy;
      float rgb[3];
      if (view.channels == 3) {
        const uchar* p00 = o.image.ptr<uchar>(y0) + 3 * x0;
        const uchar* p10 = o.image.ptr<uchar>(y0) + 3 * x1;
        const uchar* p01 = o.image.ptr<uchar>(y1) + 3 * x0;
        const uchar* p11 = o.image.ptr<uchar>(y1) + 3 * x1;
        for (int c = 0; c < 3; ++c)  // BGR bytes -> RGB
          rgb[2 - c] =
              w00 * lut[p00[c]] + w10 * lut[p10[c]] + w01 * lut[p01[c]] + w11 * lut[p11[c]];
      } else {
        const float g = w00 * lut[o.image.at<uchar>(y0, x0)] +
                        w10 * lut[o.image.at<uchar>(y0, x1)] +
                        w01 * lut[o.image.at<uchar>(y1, x0)] + w11 * lut[o.image.at<uchar>(y1, x1)];
        rgb[0] = rgb[1] = rgb[2] = g;
      }
      const double D = dist / params.reference_distance;
      weights(i, l) = static_cast<float>(facing / (D * D));
      samples(i, 3 * l) = rgb[0];
      samples(i, 3 * l + 1) = rgb[1];
      samples(i, 3 * l + 2) = rgb[2];
      ++stats.vertex_views;
    }
  }
  for (Eigen::Index i = 0; i < nv; ++i) {
    const float total = weights.row(i).sum();
    if (!(total > 0)) continue;
    weights.row(i) /= total;
    ++stats.vertices_coloured;
    for (int l = 0; l < k; ++l) {
      const float wl = weights(i, l);
      if (wl > 0) colours.row(i) += wl * samples.block(i, 3 * l, 1, 3);
    }
  }
  return stats;
}

ProjectiveColour::ProjectiveColour(int vertex_count, ProjectiveColourParams params)
    : params_(params) {
  if (vertex_count < 0) throw Error("projective colour: negative vertex count");
  validate(params_);
  sum_.setZero(vertex_count, 3);
  counts_.setZero(vertex_count);
}

ProjectionStats ProjectiveColour::add_frame(const Eigen::MatrixXd& V, const Eigen::MatrixXd& N,
                                            std::span<const CameraObservation> views) {
  if (V.rows() != sum_.rows())
    throw Error("projective colour: frame has " + std::to_string(V.rows()) +
                " vertices, accumulator " + std::to_string(sum_.rows()));
  const ProjectionStats stats = project_colours(V, N, views, params_, weights_, frame_colours_);
  if (stats.vertices_coloured == 0) return stats;  // nothing synchronised or nothing seen
  ++frames_;
  for (Eigen::Index i = 0; i < sum_.rows(); ++i) {
    if (!(weights_.row(i).sum() > 0)) continue;
    sum_.row(i) += frame_colours_.row(i).cast<double>();
    ++counts_(i);
  }
  return stats;
}

Eigen::MatrixXf ProjectiveColour::colours(const Eigen::RowVector3f& unseen) const {
  Eigen::MatrixXf rho(sum_.rows(), 3);
  for (Eigen::Index i = 0; i < sum_.rows(); ++i)
    if (counts_(i) > 0)
      rho.row(i) = (sum_.row(i) / counts_(i)).cast<float>();
    else
      rho.row(i) = unseen;
  return rho;
}

void ProjectiveColour::set_params(const ProjectiveColourParams& params) {
  validate(params);
  params_ = params;
}

void ProjectiveColour::reset() {
  sum_.setZero();
  counts_.setZero();
  frames_ = 0;
}

}  // namespace toonstage::appearance
