#pragma once
// The one place that chooses a device backend by the name the config gives it: a real backend
// from drivers/ (drivers/factory/device_factory.hpp) or a simulated one from sim/
// (sim/stage/sim_devices.hpp). Neither of those layers builds the other's devices. Used by
// StageDevices (the daemon) and by `toonstage probe` / `toonstage devices`.
//   markers: "usb-hub", "c3d-playback", "bvh-playback" (drivers) | "hub-emulator" (sim)
//   cameras: "v4l2", "aravis" (drivers)                           | "sim" (sim)
//   sync:    "gpiod" (drivers)                                    | "sim" (sim)
//   surface: "surface-playback" (drivers)
// A real backend compiled out by a TOONSTAGE_WITH_* option reports kUnsupported with the option
// to turn on; an unknown name is kInvalidArgument and lists every backend of its class.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/appearance/camera.hpp"
#include "drivers/cameras/camera_device.hpp"
#include "drivers/common/device.hpp"
#include "drivers/markers/marker_source.hpp"
#include "drivers/surfaces/surface_playback.hpp"
#include "drivers/sync/sync_line.hpp"
#include "sim/cameras/sim_camera.hpp"
#include "sim/hub/hub_emulator.hpp"
#include "sim/performer/performer.hpp"
#include "sim/sync/simulated_gpio.hpp"

namespace toonstage::host {

// What the config says about the marker source; the fields a backend does not use are ignored.
struct MarkerSourceSpec {
  std::string backend = "hub-emulator";
  std::string id = "markers";
  drivers::MarkerSettings settings;
  // usb-hub: "VID:PID" (hex) or a serial number, "" = the first hub; a path such as
  // /dev/ttyACM0 opens a hub that enumerates as a CDC-ACM serial device instead.
  std::string device;
  std::filesystem::path file;        // playback
  std::filesystem::path marker_set;  // the emulator ("" = CMU-31)
  bool loop = true;
  bool realtime = true;
  std::uint64_t max_frames = 0;  // stop after this many frames (0: endless / the file)
  // hub-emulator: noise, occlusion and faults, the performer's clip (sim::EmulatedHubSpec).
  sim::HubEmulatorOptions emulator;
  double performer_seconds = 30.0;
  std::uint32_t performer_seed = 1;
  bool stage_clock = true;
  double step_m = 0.0;
  double step_interval_s = 0.5;
};

struct CameraSpec {
  std::string backend = "sim";
  std::string id = "cam0";
  std::string device;  // v4l2: node path; aravis: device id or address
  drivers::CameraSettings settings;
  // sim: drops and delays, the view and the performer it films (sim::SimCameraSpec).
  sim::SimCameraOptions sim;
  int ring_index = 0, ring_count = 4;
  std::optional<appearance::Camera> calibration;
  bool test_pattern = false;
  double performer_seconds = 30.0;
  std::uint32_t performer_seed = 1;
  sim::PerformerOptions performer;
  bool stage_clock = true;
};

struct SyncSpec {
  std::string backend = "sim";
  std::string id = "sync";
  std::string chip = "gpiochip0";
  unsigned line = 17;
  drivers::SyncSettings settings;
  sim::SimGpioOptions sim;
};

Status make_marker_source(const MarkerSourceSpec& spec,
                          std::unique_ptr<drivers::MarkerSource>* out);
Status make_camera(const CameraSpec& spec, std::unique_ptr<drivers::CameraDevice>* out);
Status make_sync_line(const SyncSpec& spec, std::unique_ptr<drivers::SyncLine>* out);
Status make_surface_source(const std::string& backend,
                           const drivers::SurfacePlaybackOptions& options,
                           std::unique_ptr<drivers::SurfaceSource>* out);

// Every backend, real (drivers/) and simulated (sim/), in that order per class.
std::vector<drivers::BackendInfo> backends();

}  // namespace toonstage::host
