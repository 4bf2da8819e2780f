#pragma once
// GigE Vision / USB3 Vision cameras through Aravis 0.8 ("aravis" backend): open by device id,
// pixel format, region, frame rate, exposure, trigger (free-run, Software, or a hardware line
// such as Line0), a pool of stream buffers, device timestamps, and the stream's lost-packet and
// missing-frame counters. A lost camera (control lost, or no buffer for `stall_timeout`) is
// reopened with backoff. Tested against Aravis's own fake GigE Vision camera over loopback.
#include <memory>
#include <string>
#include <vector>

#include "drivers/cameras/camera_device.hpp"

namespace toonstage::drivers {

struct AravisOptions {
  std::string id = "aravis0";
  std::string device;  // Aravis device id ("Basler-2234...", an IP address); "" = first
  CameraSettings settings;
  int buffers = 8;                                // stream buffer pool
  std::chrono::milliseconds stall_timeout{2000};  // no frame this long while free-running: lost
  int packet_size = 0;                            // GigE: 0 = negotiate
  bool packet_resend = true;                      // GigE: ask the camera to resend missing packets
  Backoff backoff;
};

class AravisCamera final : public CameraDevice {
 public:
  explicit AravisCamera(AravisOptions options);
  ~AravisCamera() override;
  const std::string& id() const override;
  Status open() override;
  Status configure(const CameraSettings& settings) override;
  const CameraSettings& settings() const override;
  Status start(CameraCallback on_frame) override;
  void stop() override;
  void close() override;
  Status software_trigger() override;
  Health health() const override;
  DeviceInfo info() const override;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

struct AravisDeviceEntry {
  std::string id, vendor, model, serial, address, protocol;
};
// What Aravis can see now (GigE on every interface, USB3 Vision, and fake devices if enabled).
std::vector<AravisDeviceEntry> aravis_list_devices();

}  // namespace toonstage::drivers
