#pragma once
// Numbers under a picture: a white band below the image with lines of text, so a figure carries
// its parameters (sigma, A, bone ratios, lookahead) wherever the file goes. OpenCV's Hershey
// font: ASCII only (write "sigma", not the Greek letter).
#include <opencv2/core.hpp>

#include <string>
#include <vector>

namespace toonstage::render {

// A copy of `image` (CV_8UC3) with the lines below it, `scale` times the font's base size.
cv::Mat with_caption(const cv::Mat& image, const std::vector<std::string>& lines,
                     double scale = 0.5);

// `text` at the top-left corner (x, y) of `image`, dark on a light box (panel labels).
void draw_label(cv::Mat& image, const std::string& text, cv::Point at, double scale = 0.5);

}  // namespace toonstage::render
