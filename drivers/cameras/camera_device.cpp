#include "drivers/cameras/camera_device.hpp"

namespace toonstage::drivers {

const char* to_string(CameraTrigger t) {
  switch (t) {
    case CameraTrigger::kFreeRun: return "free-run";
    case CameraTrigger::kSoftware: return "software";
    case CameraTrigger::kHardware: return "hardware";
  }
  return "unknown";
}

bool parse_pixel_format(const std::string& name, stage::PixelFormat* out) {
  if (name == "bgr8")
    *out = stage::PixelFormat::kBgr8;
  else if (name == "gray8")
    *out = stage::PixelFormat::kGray8;
  else if (name == "yuyv")
    *out = stage::PixelFormat::kYuyv;
  else if (name == "mjpeg")
    *out = stage::PixelFormat::kMjpeg;
  else
    return false;
  return true;
}

const char* to_string(stage::PixelFormat f) {
  switch (f) {
    case stage::PixelFormat::kBgr8: return "bgr8";
    case stage::PixelFormat::kGray8: return "gray8";
    case stage::PixelFormat::kYuyv: return "yuyv";
    case stage::PixelFormat::kMjpeg: return "mjpeg";
  }
  return "unknown";
}

}  // namespace toonstage::drivers
