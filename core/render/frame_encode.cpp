#include "core/render/frame_encode.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cctype>
#include <fstream>

#include "core/common/error.hpp"

namespace toonstage::render {

namespace {
void check_frame(const cv::Mat& m) {
  if (m.empty() || m.depth() != CV_8U || (m.channels() != 3 && m.channels() != 1))
    throw Error("frame encode: expected a non-empty CV_8UC3 (BGR) or CV_8UC1 frame");
}
}  // namespace

std::vector<std::uint8_t> to_rgb_buffer(const cv::Mat& bgr) {
  check_frame(bgr);
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, bgr.channels() == 3 ? cv::COLOR_BGR2RGB : cv::COLOR_GRAY2RGB);
  return std::vector<std::uint8_t>(rgb.data, rgb.data + rgb.total() * 3);
}

std::vector<std::uint8_t> encode_jpeg(const cv::Mat& bgr, int quality) {
  check_frame(bgr);
  if (quality < 1 || quality > 100) throw Error("frame encode: JPEG quality must be 1..100");
  std::vector<std::uint8_t> out;
  if (!cv::imencode(".jpg", bgr, out, {cv::IMWRITE_JPEG_QUALITY, quality}))
    throw Error("frame encode: JPEG encoding failed");
  return out;
}

std::vector<std::uint8_t> encode_png(const cv::Mat& bgr, int compression) {
  check_frame(bgr);
  if (compression < 0 || compression > 9) throw Error("frame encode: PNG compression must be 0..9");
  std::vector<std::uint8_t> out;
  if (!cv::imencode(".png", bgr, out, {cv::IMWRITE_PNG_COMPRESSION, compression}))
    throw Error("frame encode: PNG encoding failed");
  return out;
}

void write_frame(const cv::Mat& bgr, const std::filesystem::path& file, int jpeg_quality) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  std::vector<std::uint8_t> bytes;
  if (ext == ".png")
    bytes = encode_png(bgr);
  else if (ext == ".jpg" || ext == ".jpeg")
    bytes = encode_jpeg(bgr, jpeg_quality);
  else
    throw Error("cannot write " + file.string() + ": use a .png, .jpg or .jpeg name");
  std::ofstream out(file, std::ios::binary);
  out.write(reinterpret_cast<const char*>(bytes.data()),
            static_cast<std::streamsize>(bytes.size()));
  if (!out) throw Error("cannot write " + file.string());
}

}  // namespace toonstage::render
