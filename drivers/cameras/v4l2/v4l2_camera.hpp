#pragma once
// V4L2 capture ("v4l2" backend): QUERYCAP, format negotiation (YUYV, MJPEG, GREY; size and rate
// from the settings, read back after the driver adjusts them), mmap streaming with
// REQBUFS/QBUF/DQBUF under poll, the buffer's timestamp and sequence number (gaps count as
// drops), ENODEV (or POLLERR) treated as an unplug: the device is reopened with backoff.
// All kernel access goes through V4l2Syscalls.
#include <memory>
#include <string>
#include <vector>

#include "drivers/cameras/camera_device.hpp"
#include "drivers/cameras/v4l2/v4l2_syscalls.hpp"

namespace toonstage::drivers {

struct V4l2Options {
  std::string id = "v4l2-0";
  std::string device = "/dev/video0";
  CameraSettings settings;
  int buffers = 4;
  Backoff backoff;
};

class V4l2Camera final : public CameraDevice {
 public:
  V4l2Camera(V4l2Options options, std::shared_ptr<V4l2Syscalls> sys = system_v4l2_syscalls());
  ~V4l2Camera() override;
  const std::string& id() const override;
  Status open() override;
  Status configure(const CameraSettings& settings) override;
  const CameraSettings& settings() const override;
  Status start(CameraCallback on_frame) override;
  void stop() override;
  void close() override;
  Health health() const override;
  DeviceInfo info() const override;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

struct V4l2NodeEntry {
  std::string path, card, driver, bus;
  bool capture = false;  // a video capture node with streaming I/O
};
// /dev/video* nodes and what QUERYCAP says about each.
std::vector<V4l2NodeEntry> v4l2_list_nodes(V4l2Syscalls& sys, const std::string& dev_dir = "/dev");

}  // namespace toonstage::drivers
