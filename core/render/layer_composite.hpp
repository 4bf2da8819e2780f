#pragma once
// Translucency for figures drawn in passes: a rendered layer (CV_8UC3) laid over a canvas of the
// same size where its mask (CV_8UC1, 255 = covered) is set, at an opacity. The toon renderer
// draws opaque frames; superposing a translucent original pose under a solid stylised one (the
// paper's Fig. 2/3) is a composite of two of them.
#include <opencv2/core.hpp>

namespace toonstage::render {

// canvas = canvas * (1 - a) + layer * a with a = opacity * mask / 255, per pixel. Throws
// toonstage::Error on mismatched sizes or types, or an opacity outside [0, 1].
void composite_layer(cv::Mat& canvas, const cv::Mat& layer, const cv::Mat& mask, double opacity);

}  // namespace toonstage::render
