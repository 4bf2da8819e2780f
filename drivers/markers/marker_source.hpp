#pragma once
// The marker source interface: anything that delivers stage::MarkerFrames (a USB marker hub,
// the hub emulator, C3D playback) or, for a skeletal source (BVH playback), frames that carry a
// pose of the source's own skeleton instead of markers. Backends: "usb-hub", "hub-emulator" (sim/),
// "c3d-playback", "bvh-playback". Built from plain option structs (the daemon fills them from
// its config); sim/devices/factory.hpp selects one by backend name.
//
// Lifecycle: open() -> configure() -> start(callback) -> stop() -> close(). Once started, a source
// survives the loss of its device by itself (state kReconnecting, exponential backoff) until
// stop(). The callback runs on the source's own receive thread and must not block: hand the
// frame to a bounded queue and return.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/common/error.hpp"
#include "core/motion/skeleton.hpp"
#include "core/stage/frames.hpp"
#include "drivers/common/device.hpp"

namespace toonstage::drivers {

enum class MarkerTrigger {
  kFreeRun,   // the source's own clock sets the rate
  kExternal,  // expose on the stage sync line's edges (frames then carry trigger_count)
  kMaster,    // the source drives the stage sync line
};
const char* to_string(MarkerTrigger t);

struct MarkerSettings {
  double rate_hz = 120.0;  // <= 0: the device's default / the file's native rate
  MarkerTrigger trigger = MarkerTrigger::kFreeRun;
};

using MarkerCallback = std::function<void(std::shared_ptr<const stage::MarkerFrame>)>;

// What a skeletal source streams: poses of its own skeleton (MarkerFrame::pose).
struct SkeletalStream {
  motion::Skeleton skeleton;
  double rate_hz = 0.0;          // the source's frame rate, exactly
  double metres_per_unit = 1.0;  // of the skeleton's lengths
};

class MarkerSource {
 public:
  virtual ~MarkerSource() = default;
  virtual const std::string& id() const = 0;
  // Finds and opens the device. kNotFound with a message naming what was looked for when absent.
  virtual Status open() = 0;
  // Only between open() and start().
  virtual Status configure(const MarkerSettings& settings) = 0;
  virtual Status start(MarkerCallback on_frame) = 0;
  // Stops streaming and joins the receive thread; no callback runs after it returns. Idempotent.
  virtual void stop() = 0;
  virtual void close() = 0;
  virtual Health health() const = 0;
  virtual DeviceInfo info() const = 0;
  // The label of each marker id, when the source knows them (a file's POINT:LABELS). Empty:
  // ids are indices into the marker set the source was configured with (the hub, the emulator).
  virtual std::vector<std::string> labels() const { return {}; }
  // A skeletal source (poses, not markers) says what it streams; null for marker sources.
  // Valid after open().
  virtual const SkeletalStream* skeletal() const { return nullptr; }
  // A source whose device may appear later (a hub plugged in after the daemon started): its
  // start() succeeds without the device and keeps looking for it, so a failed open() is not
  // fatal to the stage. False for files (a missing file is a configuration error).
  virtual bool waits_for_device() const { return false; }
  // A finite source (a file played once) has delivered its last frame.
  virtual bool finished() const { return false; }
};

}  // namespace toonstage::drivers
