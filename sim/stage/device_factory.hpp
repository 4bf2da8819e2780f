#pragma once
// One table that builds every device backend by name from plain option structs (the daemon
// fills them from its config; `toonstage probe` from the same). Real backends compiled out by a
// TOONSTAGE_WITH_* option report kUnsupported with the option to turn on.
//   markers: "usb-hub", "hub-emulator", "c3d-playback", "bvh-playback"
//   cameras: "v4l2", "aravis", "sim"
//   sync:    "gpiod", "sim"
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "core/appearance/camera.hpp"
#include "drivers/cameras/camera_device.hpp"
#include "drivers/markers/hub/hub_source.hpp"
#include "drivers/markers/playback/playback_source.hpp"
#include "drivers/sync/sync_line.hpp"
#include "sim/cameras/sim_camera.hpp"
#include "sim/hub/hub_emulator.hpp"
#include "sim/performer/performer.hpp"
#include "sim/sync/simulated_gpio.hpp"

namespace toonstage::sim {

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
  // hub-emulator: noise, occlusion and faults; its marker model defaults to the performer's
  // virtual markers (`performer_seconds` of procedural motion with `performer_seed`, see
  // performer_motion). Without `loop` that model ends after one clip: the emulator stops
  // sending once the clip's time (the stage clock's, with stage_clock) reaches its end.
  HubEmulatorOptions emulator;
  double performer_seconds = 30.0;
  std::uint32_t performer_seed = 1;
  bool stage_clock = true;  // pose the performer at stage_time_s() (real-time emulator only)
  double step_m = 0.0;      // latency test event (with_step); 0 = off
  double step_interval_s = 0.5;
};

struct CameraSpec {
  std::string backend = "sim";
  std::string id = "cam0";
  std::string device;  // v4l2: node path; aravis: device id or address
  drivers::CameraSettings settings;
  // sim: drops and delays (SimCameraOptions::source is replaced: the performer rendered from
  // `calibration`, else from ring position `ring_index` of `ring_count`, or the test pattern).
  SimCameraOptions sim;
  int ring_index = 0, ring_count = 4;
  std::optional<appearance::Camera> calibration;  // sim: render from here instead of the ring
  bool test_pattern = false;         // sim: GL-free pattern instead of the performer render
  double performer_seconds = 30.0;   // sim: the performer's clip (as the hub emulator's)
  std::uint32_t performer_seed = 1;  // sim: ... and its seed (as the hub emulator's)
  PerformerOptions performer;        // sim: the mesh it renders (as the pipeline's template)
  bool stage_clock = true;           // sim: pose the performer at stage_time_s()
};

struct SyncSpec {
  std::string backend = "sim";
  std::string id = "sync";
  std::string chip = "gpiochip0";
  unsigned line = 17;
  drivers::SyncSettings settings;
  SimGpioOptions sim;
};

Status make_marker_source(const MarkerSourceSpec& spec,
                          std::unique_ptr<drivers::MarkerSource>* out);
Status make_camera(const CameraSpec& spec, std::unique_ptr<drivers::CameraDevice>* out);
Status make_sync_line(const SyncSpec& spec, std::unique_ptr<drivers::SyncLine>* out);

struct BackendInfo {
  std::string device_class;  // "markers", "cameras", "sync"
  std::string name;
  bool compiled_in = true;
  bool simulated = false;
};
std::vector<BackendInfo> backends();

}  // namespace toonstage::sim
