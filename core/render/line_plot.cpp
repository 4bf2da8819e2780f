#include "core/render/line_plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "core/common/error.hpp"

namespace toonstage::render {

namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

// Tick step of 1, 2 or 5 times a power of ten giving about `count` ticks over `span`.
double nice_step(double span, int count) {
  const double raw = span / std::max(1, count);
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (const double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

std::string tick_text(double v, double step) {
  char buf[32];
  const int decimals = std::clamp(static_cast<int>(-std::floor(std::log10(step))), 0, 6);
  std::snprintf(buf, sizeof buf, "%.*f", decimals, std::abs(v) < 1e-12 ? 0.0 : v);
  return buf;
}

}  // namespace

cv::Mat draw_plot(const LinePlot& plot, int width, int height) {
  if (width < 120 || height < 80) throw Error("plot: at least 120 x 80 pixels");
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : plot.series) {
    if (s.x.size() != s.y.size()) throw Error("plot: a series' x and y differ in length");
    for (std::size_t k = 0; k < s.x.size(); ++k) {
      x0 = std::min(x0, s.x[k]), x1 = std::max(x1, s.x[k]);
      y0 = std::min(y0, s.y[k]), y1 = std::max(y1, s.y[k]);
    }
  }
  if (!(x1 > x0)) x0 = 0, x1 = 1;
  if (!(y1 > y0)) y0 -= 0.5, y1 += 0.5;
  const double ypad = 0.08 * (y1 - y0);
  y0 -= ypad, y1 += ypad;

  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int left = 64, right = 12, top = plot.title.empty() ? 12 : 30, bottom = 40;
  const cv::Rect area(left, top, width - left - right, height - top - bottom);
  auto px = [&](double x) {
    return area.x + static_cast<int>(std::lround((x - x0) / (x1 - x0) * (area.width - 1)));
  };
  auto py = [&](double y) {
    return area.y + area.height - 1 -
           static_cast<int>(std::lround((y - y0) / (y1 - y0) * (area.height - 1)));
  };
  for (const auto& [a, b] : plot.x_bands)
    cv::rectangle(img, {px(std::max(a, x0)), area.y},
                  {px(std::min(b, x1)), area.y + area.height - 1}, cv::Scalar(238, 238, 238),
                  cv::FILLED);
  // Grid and ticks.
  const double xs = nice_step(x1 - x0, 8), ys = nice_step(y1 - y0, 5);
  for (double v = std::ceil(x0 / xs) * xs; v <= x1 + 1e-12; v += xs) {
    cv::line(img, {px(v), area.y}, {px(v), area.y + area.height - 1}, cv::Scalar(225, 225, 225));
    cv::putText(img, tick_text(v, xs), {px(v) - 10, area.y + area.height + 15}, kFont, 0.4,
                cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  }
  for (double v = std::ceil(y0 / ys) * ys; v <= y1 + 1e-12; v += ys) {
    cv::line(img, {area.x, py(v)}, {area.x + area.width - 1, py(v)}, cv::Scalar(225, 225, 225));
    cv::putText(img, tick_text(v, ys), {4, py(v) + 4}, kFont, 0.4, cv::Scalar(60, 60, 60), 1,
                cv::LINE_AA);
  }
  cv::rectangle(img, area, cv::Scalar(120, 120, 120));
  for (const double v : plot.x_lines)
    for (int y = area.y; y < area.y + area.height; y += 8)
      cv::line(img, {px(v), y}, {px(v), std::min(y + 4, area.y + area.height - 1)},
               cv::Scalar(90, 90, 90));
  for (const auto& s : plot.series) {
    std::vector<cv::Point> pts;
    pts.reserve(s.x.size());
    for (std::size_t k = 0; k < s.x.size(); ++k) pts.emplace_back(px(s.x[k]), py(s.y[k]));
    if (pts.size() > 1) cv::polylines(img, pts, false, s.bgr, s.thickness, cv::LINE_AA);
  }
  for (const auto& m : plot.marks) {
    const cv::Point c(px(m.x), py(m.y));
    cv::circle(img, c, 7, m.bgr, 2, cv::LINE_AA);
    int baseline = 0;
    const cv::Size ts = cv::getTextSize(m.label, kFont, 0.45, 1, &baseline);
    // Left of the ring when it would run off the right edge.
    const int tx = c.x + 10 + ts.width < area.x + area.width ? c.x + 10 : c.x - 10 - ts.width;
    const int ty = std::clamp(c.y - 10, area.y + ts.height + 2, area.y + area.height - 4);
    cv::putText(img, m.label, {tx, ty}, kFont, 0.45, m.bgr, 1, cv::LINE_AA);
  }
  // Legend, in the corner asked for, inside the plot.
  int entries = 0, widest = 0;
  for (const auto& s : plot.series)
    if (!s.label.empty()) {
      ++entries;
      widest = std::max(widest, cv::getTextSize(s.label, kFont, 0.42, 1, nullptr).width);
    }
  const bool right_side =
      plot.legend == LegendCorner::kTopRight || plot.legend == LegendCorner::kBottomRight;
  const bool bottom_side =
      plot.legend == LegendCorner::kBottomLeft || plot.legend == LegendCorner::kBottomRight;
  const int lx = right_side ? area.x + area.width - widest - 46 : area.x + 8;
  int ly = bottom_side ? area.y + area.height - 16 * entries + 6 : area.y + 16;
  for (const auto& s : plot.series) {
    if (s.label.empty()) continue;
    cv::line(img, {lx, ly - 4}, {lx + 22, ly - 4}, s.bgr, s.thickness, cv::LINE_AA);
    cv::putText(img, s.label, {lx + 28, ly}, kFont, 0.42, cv::Scalar(30, 30, 30), 1, cv::LINE_AA);
    ly += 16;
  }
  if (!plot.title.empty())
    cv::putText(img, plot.title, {left, 20}, kFont, 0.5, cv::Scalar(20, 20, 20), 1, cv::LINE_AA);
  if (!plot.x_label.empty())
    cv::putText(img, plot.x_label, {area.x + area.width / 2 - 40, height - 6}, kFont, 0.42,
                cv::Scalar(40, 40, 40), 1, cv::LINE_AA);
  if (!plot.y_label.empty())
    cv::putText(img, plot.y_label, {4, top - 6 > 10 ? top - 6 : 10}, kFont, 0.4,
                cv::Scalar(40, 40, 40), 1, cv::LINE_AA);
  return img;
}

}  // namespace toonstage::render
