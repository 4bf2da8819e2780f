#include "core/render/layer_composite.hpp"

#include "core/common/error.hpp"

namespace toonstage::render {

void composite_layer(cv::Mat& canvas, const cv::Mat& layer, const cv::Mat& mask, double opacity) {
  if (canvas.type() != CV_8UC3 || layer.type() != CV_8UC3 || mask.type() != CV_8UC1 ||
      canvas.size() != layer.size() || canvas.size() != mask.size())
    throw Error("composite: canvas and layer must be CV_8UC3 and the mask CV_8UC1, one size");
  if (!(opacity >= 0 && opacity <= 1)) throw Error("composite: opacity must be in [0, 1]");
  for (int y = 0; y < canvas.rows; ++y) {
    auto* c = canvas.ptr<cv::Vec3b>(y);
    const auto* l = layer.ptr<cv::Vec3b>(y);
    const auto* m = mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < canvas.cols; ++x) {
      if (m[x] == 0) continue;
      const double a = opacity * m[x] / 255.0;
      for (int k = 0; k < 3; ++k)
        c[x][k] = cv::saturate_cast<std::uint8_t>(c[x][k] * (1 - a) + l[x][k] * a);
    }
  }
}

}  // namespace toonstage::render
