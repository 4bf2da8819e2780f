#pragma once
// The stage's devices as the config names them (markers, cameras, sync line), built through the
// host's device factory (device_factory.hpp: the real backends from drivers/factory, the
// simulated ones from sim/stage, chosen by name there and nowhere else), opened, started with
// callbacks that only hand frames on, and reported. Used by the pipeline's ingest and by
// `toonstage probe`.
//
// A device that fails to open is reported and left out; only the marker source is required
// (poses come from it). On the simulated stage the sync line's edges trigger the simulated
// cameras that are configured as triggered, as the trigger cable does on a real stage.
#include <nlohmann/json.hpp>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/appearance/camera.hpp"
#include "core/common/error.hpp"
#include "drivers/surfaces/surface_source.hpp"
#include "firmware-host/daemon/config.hpp"
#include "firmware-host/daemon/device_factory.hpp"
#include "sim/performer/performer.hpp"

namespace toonstage::host {

// The daemon's config sections -> the factory's specs.
// The procedural performer of `performer.subdivisions`: the pipeline's template and the mesh the
// sim cameras film (performer.seed drives the motion of both the markers and the cameras).
sim::PerformerOptions performer_options(const DaemonConfig& c);
MarkerSourceSpec marker_spec(const DaemonConfig& c);
CameraSpec camera_spec(const DaemonConfig& c, std::size_t camera);
SyncSpec sync_spec(const DaemonConfig& c);

nlohmann::json health_json(const drivers::Health& h);
nlohmann::json info_json(const drivers::DeviceInfo& d);

class StageDevices {
 public:
  struct Callbacks {
    drivers::MarkerCallback markers;
    drivers::CameraCallback camera;
    drivers::SyncCallback sync;
    drivers::SurfaceCallback surface;  // the dense surface source's frames (when configured)
  };

  struct Options {
    bool realtime = true;          // false: the marker source runs as fast as it is read
    std::uint64_t max_frames = 0;  // the marker source stops after this many (0: endless)
    bool cameras = true;           // false: poses only, the cameras are not opened
  };
  explicit StageDevices(const DaemonConfig& config, Options options);
  ~StageDevices();
  StageDevices(const StageDevices&) = delete;
  StageDevices& operator=(const StageDevices&) = delete;

  // Builds and opens every device. Fails only when the marker source cannot be opened.
  Status open();
  // Starts every opened device. Callbacks run on the drivers' threads and must not block.
  Status start(Callbacks callbacks);
  // Stops and closes every device; no callback runs after it returns. Idempotent.
  void stop();

  // Camera ids in config order (the synchroniser's camera order), and the calibrated model of
  // each (from `calibration`, or the sim ring placement for an uncalibrated sim camera; nullopt
  // when a real camera has no calibration: it cannot colour the surface).
  const std::vector<std::string>& camera_ids() const { return camera_ids_; }
  const std::vector<std::optional<appearance::Camera>>& camera_models() const { return models_; }
  // The marker source's frame rate (a file's native rate, else markers.rate_hz) and its labels
  // by marker id (empty: ids are the marker set's order). Valid after open().
  double marker_rate_hz() const;
  std::vector<std::string> marker_labels() const;
  // A skeletal source's stream (its skeleton, rate and units), or null. Valid after open().
  const drivers::SkeletalStream* skeletal() const;
  // The marker source is finite (a file played once) and has delivered its last frame.
  bool markers_finished() const;
  // The dense surface source (surface.source), or null when none is configured or it failed to
  // open (reported; the stage runs without it).
  const drivers::SurfaceSource* surface_source() const { return surface_.get(); }
  // [{name, kind, backend, state, fps, frames, drops, errors, ...}] for /api/status.
  nlohmann::json status() const;
  // Sum of the devices' drops and errors (for the metrics page), by device name.
  struct Counts {
    std::string name;
    double fps = 0;
    std::uint64_t frames = 0, drops = 0, errors = 0, reconnects = 0;
  };
  std::vector<Counts> counts() const;

 private:
  struct Camera {
    std::string id, backend;
    std::unique_ptr<drivers::CameraDevice> device;
    std::string error;  // why it is not running
  };
  DaemonConfig config_;
  Options options_;
  std::unique_ptr<drivers::MarkerSource> markers_;
  std::string markers_error_;
  std::vector<Camera> cameras_;
  std::unique_ptr<drivers::SyncLine> sync_;
  std::string sync_error_;
  std::unique_ptr<drivers::SurfaceSource> surface_;
  std::string surface_error_;
  std::vector<std::string> camera_ids_;
  std::vector<std::optional<appearance::Camera>> models_;
  bool started_ = false;
};

}  // namespace toonstage::host
