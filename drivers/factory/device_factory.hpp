#pragma once
// The real device backends by name, from plain option structs. The simulated backends are sim/'s
// (sim/stage/sim_devices.hpp); the daemon and the CLI choose between the two in
// firmware-host/daemon/device_factory.hpp, so neither layer builds the other's devices. A real
// backend compiled out by a TOONSTAGE_WITH_* option reports kUnsupported with the option to
// turn on.
//   markers: "usb-hub", "c3d-playback", "bvh-playback"
//   cameras: "v4l2", "aravis"
//   sync:    "gpiod"
//   surface: "surface-playback"
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/common/error.hpp"
#include "drivers/cameras/camera_device.hpp"
#include "drivers/common/device.hpp"
#include "drivers/markers/marker_source.hpp"
#include "drivers/surfaces/surface_playback.hpp"
#include "drivers/sync/sync_line.hpp"

namespace toonstage::drivers {

struct MarkerSourceSpec {
  std::string backend = "usb-hub";
  std::string id = "markers";
  MarkerSettings settings;
  // usb-hub: "VID:PID" (hex) or a serial number, "" = the first hub; a path such as
  // /dev/ttyACM0 opens a hub that enumerates as a CDC-ACM serial device instead.
  std::string device;
  std::filesystem::path file;  // playback
  bool loop = true;
  bool realtime = true;
  std::uint64_t max_frames = 0;  // playback: stop after this many frames (0: the file)
};

struct CameraSpec {
  std::string backend = "v4l2";
  std::string id = "cam0";
  std::string device;  // v4l2: node path ("" = /dev/video0); aravis: device id or address
  CameraSettings settings;
};

struct SyncSpec {
  std::string backend = "gpiod";
  std::string id = "sync";
  std::string chip = "gpiochip0";
  unsigned line = 17;
  SyncSettings settings;
};

// Each returns kInvalidArgument for a backend name that is not one of the real ones above.
Status make_marker_source(const MarkerSourceSpec& spec, std::unique_ptr<MarkerSource>* out);
Status make_camera(const CameraSpec& spec, std::unique_ptr<CameraDevice>* out);
Status make_sync_line(const SyncSpec& spec, std::unique_ptr<SyncLine>* out);
// The dense surface source: only "surface-playback" (the options' folder, rate, loop).
Status make_surface_source(const std::string& backend, const SurfacePlaybackOptions& options,
                           std::unique_ptr<SurfaceSource>* out);

// The real backends, whether or not compiled in.
std::vector<BackendInfo> backends();
// Whether `name` is one of the real backends of `device_class` (compiled in or not).
bool is_backend(std::string_view device_class, std::string_view name);

}  // namespace toonstage::drivers
