#pragma once
// The marker hub as a MarkerSource, over any HubTransport: handshake (Hello -> Identify, version
// check), configure (SetRate, SetTrigger), Start, then a receive thread that decodes packets,
// accounts drops/duplicates/late frames from the hub frame counter, answers nothing but keeps
// the hub clock in view with periodic TimeSync, and reconnects with backoff when the link dies.
#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <thread>

#include "drivers/common/sequence.hpp"
#include "drivers/markers/hub/hub_protocol.hpp"
#include "drivers/markers/hub/hub_transport.hpp"
#include "drivers/markers/marker_source.hpp"

namespace toonstage::drivers {

namespace hub {
// A decoded marker as the stage sees it: an occluded one (WireMarker::occluded: negative
// residual, NaN or Inf anywhere) is invalid (residual < 0, -1 unless the hub sent its own
// negative value), and a non-finite position becomes the origin, so no NaN/Inf reaches the
// solver, the poses, SSE or OSC.
stage::Marker to_stage_marker(const WireMarker& m);
}  // namespace hub

struct HubSourceOptions {
  std::string id = "hub0";
  std::string backend = "usb-hub";  // reported in DeviceInfo
  MarkerSettings settings;
  std::chrono::milliseconds command_timeout{500};
  std::chrono::milliseconds time_sync_interval{1000};
  Backoff backoff;
  // start() without the hub (absent, no permission yet, not answering) starts the receive thread
  // anyway: it looks for the hub with `backoff` as after an unplug, state kReconnecting and
  // last_error saying what is missing. A stage powered up before its hub must not fail to start
  // (the service would loop on restarts). Off: start() fails as open() does.
  bool wait_for_device = true;
};

class HubMarkerSource final : public MarkerSource {
 public:
  HubMarkerSource(std::unique_ptr<hub::HubTransport> transport, HubSourceOptions options);
  ~HubMarkerSource() override;

  const std::string& id() const override { return options_.id; }
  Status open() override;
  Status configure(const MarkerSettings& settings) override;
  Status start(MarkerCallback on_frame) override;
  void stop() override;
  void close() override;
  Health health() const override;
  DeviceInfo info() const override;
  bool waits_for_device() const override { return options_.wait_for_device; }
  // True once the hub answered (open() or the receive thread's first connect).
  bool connected_once() const { return connected_once_.load(); }

  // Latest clock estimate from TimeSync: hub_us - host_us at the round trip's midpoint, and the
  // round-trip time. Both 0 before the first reply.
  std::int64_t clock_offset_us() const { return clock_offset_us_.load(); }
  std::int64_t round_trip_us() const { return rtt_us_.load(); }

 private:
  Status handshake();  // Hello/Identify + configure, on the calling thread
  Status send(const hub::Message& m, std::uint16_t* seq = nullptr);
  // Sends a command and waits for its Ack (or Error), dispatching other packets meanwhile.
  Status command(const hub::Message& m);
  // Reads once (up to `timeout`) and dispatches decoded packets.
  Status pump(std::chrono::milliseconds timeout);
  void on_packet(hub::Packet&& p);
  void run(bool connected);
  // Connects, handshakes and starts the stream with backoff until it works or stop(); true when
  // connected.
  bool reconnect();
  bool sleep_unless_stopped(std::chrono::milliseconds d);

  std::unique_ptr<hub::HubTransport> transport_;
  HubSourceOptions options_;
  hub::StreamDecoder decoder_;
  SequenceTracker sequence_;
  CounterUnwrapper unwrap_;
  HealthTracker health_;
  MarkerCallback on_frame_;
  std::uint16_t tx_seq_ = 0;
  // The command being waited for (type + seq) and its outcome.
  struct Pending {
    bool active = false;
    hub::MsgType type{};
    std::uint16_t seq = 0;
    bool done = false;
    Status result;
  } pending_;
  std::optional<hub::Identify> identity_;
  mutable std::mutex info_mutex_;
  std::atomic<std::int64_t> clock_offset_us_{0}, rtt_us_{0};
  std::atomic<bool> stop_{false};
  std::mutex stop_mutex_;
  std::condition_variable stop_cv_;
  std::thread thread_;
  bool opened_ = false;
  std::atomic<bool> connected_once_{false};
  std::uint64_t telemetry_drops_ = 0;
};

}  // namespace toonstage::drivers
