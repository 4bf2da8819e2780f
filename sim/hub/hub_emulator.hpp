#pragma once
// The marker hub's firmware, emulated: it speaks the exact protocol bytes of
// drivers/markers/hub/hub_protocol.hpp (same codec) over one end of a socketpair, so the host
// side under test is the real decoder and session. Frames come from a MarkerModel (virtual
// markers of a motion clip), with noise, occlusions, and injected faults: dropped, duplicated,
// corrupted and reordered packets, unplug/replug, and a drifting hub clock.
//
// Fault accounting: the deterministic plan (frame indices) gives exact host-side counts:
//   host drops == dropped + corrupted,  duplicates == duplicated,  late == reordered,
//   crc errors == corrupted,  reconnects == unplugs,
// plus queue_drops in drops when the host stops reading in real-time mode (the hub's queue
// overflows, as Telemetry reports). One fault per frame: drop > corrupt > reorder > duplicate.
// Frame indices count generated frames over the emulator's lifetime (they do not restart on
// replug, while the wire frame counter does, like a power-cycled hub).
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "core/common/error.hpp"
#include "core/motion/skeleton.hpp"
#include "core/stage/frames.hpp"
#include "drivers/markers/hub/hub_transport.hpp"

namespace toonstage::sim {

// Marker positions at `t` seconds since the stream started. Marker ids are the index in `out`
// unless the model sets them.
using MarkerModel = std::function<void(double t, std::vector<stage::Marker>& out)>;

// Markers at the joints of a clip (looped), scaled by `scale` (e.g. 0.0254 for inch BVH files):
// the stand-in until a marker set's virtual markers are wired.
MarkerModel joint_marker_model(motion::MotionClip clip, double scale = 1.0);

struct HubFaultPlan {
  // Deterministic faults, by generated-frame index (0-based).
  std::set<std::uint64_t> drop;       // never sent
  std::set<std::uint64_t> duplicate;  // sent twice
  std::set<std::uint64_t> corrupt;    // one payload bit flipped (CRC catches it)
  std::set<std::uint64_t> reorder;    // held back and sent after the next frame
  struct Unplug {
    std::uint64_t after_frame;       // unplug once this frame was generated
    std::chrono::milliseconds down;  // how long until it can be plugged in again
  };
  std::vector<Unplug> unplug;
  // Not on the bus for this long after the emulator is built: a stage powered up before its
  // hub (the host must start without it and find it when it appears, as after an unplug).
  std::chrono::milliseconds absent_at_start{0};
  // Random faults: per-frame probabilities, seeded.
  double drop_prob = 0, duplicate_prob = 0, corrupt_prob = 0, reorder_prob = 0;
  std::uint64_t seed = 1;
  // The hub clock: hub_us = offset + host_us * (1 + drift_ppm * 1e-6).
  double clock_drift_ppm = 0;
  std::int64_t clock_offset_us = 0;
};

struct HubEmulatorOptions {
  std::string model = "toonstage hub emulator";
  std::string serial = "EMU-0001";
  std::uint16_t fw_major = 1, fw_minor = 0, fw_patch = 0;
  double default_rate_hz = 120.0;
  double max_rate_hz = 1000.0;
  MarkerModel markers;          // required
  double noise_stddev_m = 0.0;  // Gaussian noise on each coordinate
  double occlusion_prob = 0.0;  // a marker is reported occluded (residual -1)
  std::uint64_t noise_seed = 7;
  bool realtime = true;          // pace by the hub clock; false: as fast as the host reads
  std::uint64_t max_frames = 0;  // stop generating after this many (0: endless)
  // The end of the stream: generation stops for good the first time this returns true for the
  // stream time t of the next frame (seconds since Start; unset: never). A non-looping clip.
  using StopWhen = std::function<bool(double t)>;
  StopWhen stop_when;
  std::chrono::milliseconds telemetry_interval{1000};
  HubFaultPlan faults;
};

class HubEmulator {
 public:
  explicit HubEmulator(HubEmulatorOptions options);
  ~HubEmulator();
  HubEmulator(const HubEmulator&) = delete;
  HubEmulator& operator=(const HubEmulator&) = delete;

  // Plugs a host in: returns the host's end of a new socketpair (the caller owns it).
  // kNotFound while unplugged by a fault, kBusy while another host is connected.
  Status connect(int* host_fd);

  struct Counts {
    std::uint64_t generated = 0, sent = 0, dropped = 0, duplicated = 0, corrupted = 0,
                  reordered = 0, unplugs = 0, occluded = 0, commands = 0, bad_commands = 0,
                  queue_drops = 0;
  };
  Counts counts() const;
  bool connected() const { return connected_.load(); }
  // False while unplugged by a fault.
  bool present() const;
  const std::string& serial() const { return options_.serial; }
  // The hub clock now, in microseconds.
  std::int64_t hub_time_us() const;
  void shutdown();

 private:
  void session(int fd);
  const HubEmulatorOptions options_;
  mutable std::mutex mutex_;
  Counts counts_;
  std::atomic<bool> connected_{false};
  std::atomic<bool> shutdown_{false};
  stage::Nanos unplugged_until_ = 0;
  std::uint64_t next_index_ = 0;  // generated-frame index across sessions
  bool ended_ = false;            // stop_when said so (across sessions, like next_index_)
  std::thread thread_;
};

// The "hub-emulator" backend's transport: each connect() plugs into the emulator.
std::unique_ptr<drivers::hub::HubTransport> make_emulator_transport(
    std::shared_ptr<HubEmulator> emulator);

}  // namespace toonstage::sim
