#pragma once
// A small line plot drawn with OpenCV (curves over time, labelled marks, a legend), for the
// gallery's filter figure: no plotting library, and the picture is a plain 8-bit image.
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace toonstage::render {

struct PlotSeries {
  std::vector<double> x, y;  // same length
  cv::Scalar bgr{0, 0, 0};
  int thickness = 2;
  std::string label;  // in the legend; empty = not listed
};

struct PlotMark {
  double x = 0, y = 0;
  std::string label;
  cv::Scalar bgr{0, 0, 255};
};

enum class LegendCorner { kTopLeft, kBottomLeft, kTopRight, kBottomRight };

struct LinePlot {
  std::string title, x_label, y_label;
  LegendCorner legend = LegendCorner::kTopLeft;  // where the curves leave room
  std::vector<PlotSeries> series;
  std::vector<PlotMark> marks;  // a ring at (x, y) and its label
  std::vector<double> x_lines;  // dashed vertical lines (e.g. the fastest instant)
  std::vector<std::pair<double, double>> x_bands;  // shaded x ranges (a window)
};

// CV_8UC3 width x height, white background. Throws toonstage::Error for a series whose x and y
// differ in length or a size below 120 x 80.
cv::Mat draw_plot(const LinePlot& plot, int width, int height);

}  // namespace toonstage::render
