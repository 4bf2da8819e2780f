#pragma once
// The surface source interface: a dense captured surface (the paper's §4 input: a multi-view
// reconstruction or a surface-capture system) delivered as one mesh a frame with fixed
// connectivity. Backends: "surface-playback" (a folder of OBJ/PLY frames, surface_playback.hpp).
//
// Lifecycle as the other device classes: open() -> start(callback) -> stop() -> close(). The
// callback runs on the source's own thread and must not block.
#include <Eigen/Core>

#include <functional>
#include <memory>
#include <string>

#include "core/common/error.hpp"
#include "core/stage/frames.hpp"
#include "drivers/common/device.hpp"

namespace toonstage::drivers {

struct SurfaceFrame {
  std::string source;
  std::uint64_t sequence = 0;       // the capture's frame index
  std::int64_t device_time_us = 0;  // capture time in the source's clock
  stage::Nanos host_receipt_ns = 0;
  Eigen::MatrixXd vertices;  // #V by 3, the source's units; faces: SurfaceSource::faces()
  Eigen::MatrixXf colours;   // #V by 3 linear RGB in [0, 1], or empty
};

using SurfaceCallback = std::function<void(std::shared_ptr<const SurfaceFrame>)>;

class SurfaceSource {
 public:
  virtual ~SurfaceSource() = default;
  virtual const std::string& id() const = 0;
  // Finds and reads what the source needs to say its shape; errors name the file.
  virtual Status open() = 0;
  virtual Status start(SurfaceCallback on_frame) = 0;
  virtual void stop() = 0;
  virtual void close() = 0;
  virtual Health health() const = 0;
  virtual DeviceInfo info() const = 0;
  // Valid after open(): the connectivity every frame shares, the frame rate, metres per unit.
  virtual const Eigen::MatrixXi& faces() const = 0;
  virtual double rate_hz() const = 0;
  virtual double metres_per_unit() const = 0;
  // A finite source (a sequence played once) has delivered its last frame.
  virtual bool finished() const { return false; }
};

}  // namespace toonstage::drivers
