#pragma once
// The camera interface: anything that delivers stage::CameraFrames. Backends: "v4l2", "aravis"
// (drivers/cameras/), "sim" (sim/cameras/). Built from plain option structs; selected by backend
// name in sim/devices/factory.hpp.
//
// Lifecycle: open() -> configure() -> start(callback) -> stop() -> close(). Once started, a
// camera survives an unplug by itself (kReconnecting, backoff) until stop(). The callback runs on
// the camera's own thread and must not block. Frames carry the device timestamp, the host
// arrival time, the device sequence number (gaps are counted as drops) and a decoded image
// (CV_8UC3 BGR or CV_8UC1).
#include <functional>
#include <memory>
#include <string>

#include "core/common/error.hpp"
#include "core/stage/frames.hpp"
#include "drivers/common/device.hpp"

namespace toonstage::drivers {

enum class CameraTrigger {
  kFreeRun,   // the camera's own frame rate
  kSoftware,  // one frame per software_trigger()
  kHardware,  // one frame per edge on the trigger input (e.g. Line0)
};
const char* to_string(CameraTrigger t);

struct CameraSettings {
  int width = 640;
  int height = 480;
  double fps = 30.0;
  stage::PixelFormat format = stage::PixelFormat::kBgr8;  // what the device sends
  CameraTrigger trigger = CameraTrigger::kFreeRun;
  std::string trigger_line = "Line0";  // hardware trigger input (GenICam TriggerSource)
  double exposure_us = 0.0;            // 0: leave the device's setting
};

// "bgr8" | "gray8" | "yuyv" | "mjpeg"; false when unknown.
bool parse_pixel_format(const std::string& name, stage::PixelFormat* out);
const char* to_string(stage::PixelFormat f);

using CameraCallback = std::function<void(std::shared_ptr<const stage::CameraFrame>)>;

class CameraDevice {
 public:
  virtual ~CameraDevice() = default;
  virtual const std::string& id() const = 0;
  virtual Status open() = 0;
  // Only between open() and start(). Negotiation may adjust values (read back with settings()).
  virtual Status configure(const CameraSettings& settings) = 0;
  virtual const CameraSettings& settings() const = 0;
  virtual Status start(CameraCallback on_frame) = 0;
  virtual void stop() = 0;
  virtual void close() = 0;
  // Requests one frame in kSoftware trigger mode.
  virtual Status software_trigger() {
    return {Status::Code::kUnsupported, id() + ": no software trigger"};
  }
  virtual Health health() const = 0;
  virtual DeviceInfo info() const = 0;
};

}  // namespace toonstage::drivers
