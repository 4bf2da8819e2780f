#pragma once
// Frames out of the renderer: RGB buffers, PNG and JPEG (OpenCV's encoders: libpng and
// libjpeg-turbo).
#include <opencv2/core.hpp>

#include <cstdint>
#include <filesystem>
#include <vector>

namespace toonstage::render {

// The BGR8 frame as a tightly packed RGB8 buffer (width * height * 3 bytes, rows top-down).
std::vector<std::uint8_t> to_rgb_buffer(const cv::Mat& bgr);

// JPEG of a BGR8 (or gray) frame, quality 1..100. Throws toonstage::Error on bad input.
std::vector<std::uint8_t> encode_jpeg(const cv::Mat& bgr, int quality = 80);
// PNG, compression 0..9 (higher = smaller, slower).
std::vector<std::uint8_t> encode_png(const cv::Mat& bgr, int compression = 3);

// Writes PNG or JPEG by the file's extension (.png, .jpg, .jpeg). Throws toonstage::Error when
// the extension is unknown or the file cannot be written.
void write_frame(const cv::Mat& bgr, const std::filesystem::path& file, int jpeg_quality = 90);

}  // namespace toonstage::render
