#pragma once
// The simulated device backends by name, from plain option structs: the hub firmware emulator
// (the real hub session and codec over an emulated transport), the performer-filming sim camera
// and the simulated sync line. Real backends are drivers/' (drivers/factory/device_factory.hpp);
// firmware-host/daemon/device_factory.hpp chooses between the two.
//   markers: "hub-emulator"
//   cameras: "sim"
//   sync:    "sim"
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
#include "drivers/sync/sync_line.hpp"
#include "sim/cameras/sim_camera.hpp"
#include "sim/hub/hub_emulator.hpp"
#include "sim/performer/performer.hpp"
#include "sim/sync/simulated_gpio.hpp"

namespace toonstage::sim {

struct EmulatedHubSpec {
  std::string id = "markers";
  drivers::MarkerSettings settings;
  std::filesystem::path marker_set;  // "" = CMU-31
  bool loop = true;
  bool realtime = true;
  std::uint64_t max_frames = 0;  // stop after this many frames (0: endless / the clip)
  // Noise, occlusion and faults; the marker model defaults to the performer's virtual markers
  // (`performer_seconds` of procedural motion with `performer_seed`, see performer_motion).
  // Without `loop` that model ends after one clip: the emulator stops sending once the clip's
  // time (the stage clock's, with stage_clock) reaches its end.
  HubEmulatorOptions emulator;
  double performer_seconds = 30.0;
  std::uint32_t performer_seed = 1;
  bool stage_clock = true;  // pose the performer at stage_time_s() (real-time emulator only)
  double step_m = 0.0;      // latency test event (with_step); 0 = off
  double step_interval_s = 0.5;
};

struct SimCameraSpec {
  std::string id = "cam0";
  drivers::CameraSettings settings;
  // Drops and delays (SimCameraOptions::source is replaced: the performer rendered from
  // `calibration`, else from ring position `ring_index` of `ring_count`, or the test pattern).
  SimCameraOptions sim;
  int ring_index = 0, ring_count = 4;
  std::optional<appearance::Camera> calibration;  // render from here instead of the ring
  bool test_pattern = false;                      // GL-free pattern instead of the performer
  double performer_seconds = 30.0;                // the performer's clip (as the hub emulator's)
  std::uint32_t performer_seed = 1;               // ... and its seed (as the hub emulator's)
  PerformerOptions performer;                     // the mesh it renders (the pipeline's template)
  bool stage_clock = true;                        // pose the performer at stage_time_s()
};

struct SimSyncSpec {
  std::string id = "sync";
  std::string chip = "gpiochip0";
  unsigned line = 17;
  drivers::SyncSettings settings;
  SimGpioOptions sim;
};

Status make_emulated_hub(const EmulatedHubSpec& spec, std::unique_ptr<drivers::MarkerSource>* out);
Status make_sim_camera(const SimCameraSpec& spec, std::unique_ptr<drivers::CameraDevice>* out);
Status make_sim_sync(const SimSyncSpec& spec, std::unique_ptr<drivers::SyncLine>* out);

// The simulated backends ("hub-emulator", "sim", "sim"), always compiled in.
std::vector<drivers::BackendInfo> backends();

}  // namespace toonstage::sim
