#include "core/render/caption.hpp"

#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "core/common/error.hpp"

namespace toonstage::render {

namespace {
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
}

cv::Mat with_caption(const cv::Mat& image, const std::vector<std::string>& lines, double scale) {
  if (image.type() != CV_8UC3) throw Error("caption: the image must be CV_8UC3");
  const int pad = 6, margin = 8;
  // Long lines wrap at spaces (a continuation is indented), so no number is cut off.
  std::vector<std::string> wrapped;
  for (const auto& line : lines) {
    std::string rest = line, indent;
    while (!rest.empty()) {
      std::size_t cut = rest.size();
      auto fits = [&](std::size_t n) {
        return cv::getTextSize(indent + rest.substr(0, n), kFont, scale, 1, nullptr).width <=
               image.cols - 2 * margin;
      };
      while (cut > 0 && !fits(cut)) {
        const std::size_t sp = rest.rfind(' ', cut - 1);
        cut = sp == std::string::npos || sp == 0 ? cut - 1 : sp;
      }
      if (cut == 0) cut = 1;
      wrapped.push_back(indent + rest.substr(0, cut));
      rest = rest.substr(cut);
      while (!rest.empty() && rest.front() == ' ') rest.erase(0, 1);
      indent = "    ";
    }
  }
  int baseline = 0;
  const int line_h = cv::getTextSize("Ag", kFont, scale, 1, &baseline).height + baseline +
                     static_cast<int>(8 * scale);
  cv::Mat out(image.rows + pad * 2 + line_h * static_cast<int>(wrapped.size()), image.cols, CV_8UC3,
              cv::Scalar(255, 255, 255));
  image.copyTo(out(cv::Rect(0, 0, image.cols, image.rows)));
  cv::line(out, {0, image.rows}, {image.cols - 1, image.rows}, cv::Scalar(200, 200, 200), 1);
  for (std::size_t k = 0; k < wrapped.size(); ++k) {
    const int y = image.rows + pad + line_h * static_cast<int>(k + 1) - baseline;
    cv::putText(out, wrapped[k], {margin, y}, kFont, scale, cv::Scalar(20, 20, 20), 1, cv::LINE_AA);
  }
  return out;
}

void draw_label(cv::Mat& image, const std::string& text, cv::Point at, double scale) {
  int baseline = 0;
  const cv::Size s = cv::getTextSize(text, kFont, scale, 1, &baseline);
  const cv::Rect box(at.x, at.y, s.width + 8, s.height + baseline + 6);
  cv::rectangle(image, box & cv::Rect(0, 0, image.cols, image.rows), cv::Scalar(245, 245, 245),
                cv::FILLED);
  cv::putText(image, text, {at.x + 4, at.y + 3 + s.height}, kFont, scale, cv::Scalar(20, 20, 20), 1,
              cv::LINE_AA);
}

}  // namespace toonstage::render
