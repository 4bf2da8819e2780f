#include "drivers/markers/hub/hub_source.hpp"

#include <pthread.h>

#include <array>
#include <cmath>

#include "core/common/log.hpp"
#include "core/common/thread_priority.hpp"

namespace toonstage::drivers {

stage::Marker hub::to_stage_marker(const WireMarker& m) {
  stage::Marker mk;
  mk.id = m.id;
  const bool finite = std::isfinite(m.x) && std::isfinite(m.y) && std::isfinite(m.z);
  if (finite) mk.position = {m.x, m.y, m.z};  // else it stays at the origin
  if (!m.occluded()) {
    mk.residual = m.residual;
  } else {
    // The hub's own negative residual is kept (as before); NaN/Inf anywhere makes it -1.
    mk.residual = finite && std::isfinite(m.residual) && m.residual < 0.0f ? m.residual : -1.0f;
  }
  return mk;
}
namespace {

auto logger() {
  return log::get("hub");
}

std::int64_t now_us() {
  return stage::monotonic_now_ns() / 1000;
}

hub::TriggerMode wire_trigger(MarkerTrigger t) {
  switch (t) {
    case MarkerTrigger::kFreeRun: return hub::TriggerMode::kFreeRun;
    case MarkerTrigger::kExternal: return hub::TriggerMode::kExternal;
    case MarkerTrigger::kMaster: return hub::TriggerMode::kMaster;
  }
  return hub::TriggerMode::kFreeRun;
}

}  // namespace

HubMarkerSource::HubMarkerSource(std::unique_ptr<hub::HubTransport> transport,
                                 HubSourceOptions options)
    : transport_(std::move(transport)), options_(std::move(options)) {}

HubMarkerSource::~HubMarkerSource() {
  close();
}

Status HubMarkerSource::send(const hub::Message& m, std::uint16_t* seq) {
  const std::uint16_t s = tx_seq_++;
  if (seq) *seq = s;
  return transport_->write(hub::encode_frame(hub::Packet{s, m}));
}

Status HubMarkerSource::pump(std::chrono::milliseconds timeout) {
  std::array<std::uint8_t, 4096> buf;
  std::size_t n = 0;
  Status s = transport_->read(buf, timeout, &n);
  if (!s) return s;
  decoder_.feed(
      std::span<const std::uint8_t>(buf.data(), n),
      [this](hub::Packet&& p) { on_packet(std::move(p)); },
      [this](hub::DecodeError e, const std::string& msg, std::uint64_t offset) {
        const std::string text = transport_->describe() + ": byte " + std::to_string(offset) +
                                 ": " + hub::to_string(e) + " (" + msg + ")";
        logger()->warn("{}: {}", options_.id, text);
        health_.on_error(text);
        health_.add_counter(e == hub::DecodeError::kCrc ? "crc_errors" : "framing_errors");
      });
  return Status::ok();
}

Status HubMarkerSource::command(const hub::Message& m) {
  pending_ = Pending{};
  pending_.active = true;
  // Hello is answered by Identify; every other command by Ack with its seq.
  pending_.type = hub::type_of(m);
  if (Status s = send(m, &pending_.seq); !s) {
    pending_.active = false;
    return s;
  }
  const auto deadline = std::chrono::steady_clock::now() + options_.command_timeout;
  while (!pending_.done) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      pending_.active = false;
      return {Status::Code::kTimeout, transport_->describe() + ": no reply to " +
                                          hub::to_string(pending_.type) + " within " +
                                          std::to_string(options_.command_timeout.count()) + " ms"};
    }
    if (Status s = pump(std::min(left, std::chrono::milliseconds(50))); !s) {
      pending_.active = false;
      return s;
    }
  }
  pending_.active = false;
  return pending_.result;
}

Status HubMarkerSource::handshake() {
  decoder_.reset();
  if (Status s = command(hub::Hello{}); !s) return s;
  hub::Identify id;
  {
    std::lock_guard lock(info_mutex_);
    id = *identity_;
  }
  if (id.version != hub::kProtocolVersion)
    return {Status::Code::kUnsupported, transport_->describe() + ": hub speaks protocol version " +
                                            std::to_string(id.version) + ", this host " +
                                            std::to_string(hub::kProtocolVersion)};
  const auto& st = options_.settings;
  if (st.rate_hz > 0) {
    const auto mhz = static_cast<std::uint32_t>(std::llround(st.rate_hz * 1000.0));
    if (id.max_rate_mhz && mhz > id.max_rate_mhz)
      return {Status::Code::kInvalidArgument, options_.id + ": rate " + std::to_string(st.rate_hz) +
                                                  " Hz above the hub's " +
                                                  std::to_string(id.max_rate_mhz / 1000.0) + " Hz"};
    if (Status s = command(hub::SetRate{mhz}); !s) return s;
  }
  if (st.trigger == MarkerTrigger::kExternal && !(id.capabilities & hub::kCapExternalTrigger))
    return {Status::Code::kUnsupported, options_.id + ": hub has no external trigger input"};
  if (st.trigger == MarkerTrigger::kMaster && !(id.capabilities & hub::kCapTriggerOut))
    return {Status::Code::kUnsupported, options_.id + ": hub cannot drive the trigger line"};
  return command(hub::SetTrigger{wire_trigger(st.trigger)});
}

Status HubMarkerSource::open() {
  if (opened_) return Status::ok();
  if (Status s = transport_->connect(); !s) {
    health_.on_error(s.message());
    return s;
  }
  if (Status s = handshake(); !s) {
    transport_->disconnect();
    health_.on_error(s.message());
    return s;
  }
  opened_ = true;
  connected_once_ = true;
  health_.set_state(DeviceState::kOpen);
  logger()->info("{}: opened {} ({} {}, firmware {})", options_.id, transport_->describe(),
                 identity_->model, identity_->serial, info().firmware);
  return Status::ok();
}

Status HubMarkerSource::configure(const MarkerSettings& settings) {
  if (thread_.joinable()) return {Status::Code::kBusy, options_.id + ": configure while streaming"};
  options_.settings = settings;
  if (!opened_) return Status::ok();  // applied at open()
  return handshake();
}

Status HubMarkerSource::start(MarkerCallback on_frame) {
  if (thread_.joinable()) return {Status::Code::kBusy, options_.id + ": already started"};
  Status s = opened_ ? Status::ok() : open();
  // A hub that is there but wrong (protocol version, rate, trigger) or a build without the
  // transport is a configuration error; waiting would not fix it.
  const bool fatal =
      s.code() == Status::Code::kUnsupported || s.code() == Status::Code::kInvalidArgument;
  if (!s && (!options_.wait_for_device || fatal)) return s;
  on_frame_ = std::move(on_frame);
  sequence_.reset();
  unwrap_.reset();
  const bool connected = static_cast<bool>(s);
  if (connected) {
    if (s = command(hub::Start{}); !s) {
      health_.on_error(s.message());
      return s;
    }
  }
  stop_ = false;
  if (connected) {
    health_.set_state(DeviceState::kStreaming);
  } else {
    logger()->warn("{}: {}; waiting for the hub", options_.id, s.message());
    health_.set_state(DeviceState::kReconnecting);
  }
  thread_ = std::thread([this, connected] { run(connected); });
  return Status::ok();
}

bool HubMarkerSource::sleep_unless_stopped(std::chrono::milliseconds d) {
  // In slices, so a hotplug arrival ends the backoff early.
  const auto end = std::chrono::steady_clock::now() + d;
  std::unique_lock lock(stop_mutex_);
  while (std::chrono::steady_clock::now() < end) {
    const auto slice = std::min<std::chrono::steady_clock::duration>(
        end - std::chrono::steady_clock::now(), std::chrono::milliseconds(20));
    if (stop_cv_.wait_for(lock, slice, [this] { return stop_.load(); })) return false;
    if (transport_->arrival_pending()) return true;
  }
  return true;
}

bool HubMarkerSource::reconnect() {
  options_.backoff.reset();
  while (!stop_) {
    if (!sleep_unless_stopped(options_.backoff.next())) break;
    sequence_.reset();  // a replugged hub restarts its frame counter
    unwrap_.reset();
    Status c = transport_->connect();
    if (c) c = handshake();
    if (c) c = command(hub::Start{});
    if (c) return true;
    // The first failure is in last_error already; each retry's is a debug line, not an error.
    logger()->debug("{}: reconnect failed: {}", options_.id, c.message());
    transport_->disconnect();
  }
  return false;
}

void HubMarkerSource::run(bool connected) {
  // A packet's receipt starts the pose path's latency: this thread must not wait for a core.
  pthread_setname_np(pthread_self(), "hub-rx");
  make_thread_latency_critical(latency_critical_priority());
  if (!connected) {
    // Started without the hub: found as after an unplug, but not counted as a reconnect (it
    // was never lost).
    if (!reconnect()) return;
    opened_ = true;  // close() disconnects; stop() joined this thread before reading it
    connected_once_ = true;
    health_.set_state(DeviceState::kStreaming);
    logger()->info("{}: the hub appeared: {}", options_.id, transport_->describe());
  }
  auto last_sync = std::chrono::steady_clock::now() - options_.time_sync_interval;
  while (!stop_) {
    Status s = pump(std::chrono::milliseconds(50));
    if (s && identity_ && (identity_->capabilities & hub::kCapTimeSync) &&
        std::chrono::steady_clock::now() - last_sync >= options_.time_sync_interval) {
      last_sync = std::chrono::steady_clock::now();
      s = send(hub::TimeSync{static_cast<std::uint64_t>(now_us())});
    }
    if (s) continue;
    // Lost the device: report, then retry with backoff until it is back or we are stopped.
    logger()->warn("{}: {}; reconnecting", options_.id, s.message());
    health_.on_error(s.message());
    health_.set_state(DeviceState::kReconnecting);
    transport_->disconnect();
    if (reconnect()) {
      health_.add_reconnect();
      health_.set_state(DeviceState::kStreaming);
      logger()->info("{}: reconnected to {}", options_.id, transport_->describe());
    }
  }
}

void HubMarkerSource::on_packet(hub::Packet&& p) {
  if (auto* mp = std::get_if<hub::MarkerPacket>(&p.message)) {
    const stage::Nanos receipt = stage::monotonic_now_ns();
    const std::uint64_t seq = unwrap_.unwrap(mp->frame);
    const auto r = sequence_.observe(seq);
    switch (r.verdict) {
      case SequenceTracker::Verdict::kGap: health_.add_drops(r.missed); break;
      case SequenceTracker::Verdict::kLate:
        health_.remove_drops(1);
        health_.add_late();
        break;
      case SequenceTracker::Verdict::kDuplicate: health_.add_duplicate(); break;
      case SequenceTracker::Verdict::kStale: health_.add_counter("stale"); break;
      default: break;
    }
    if (!r.deliver()) return;
    auto frame = std::make_shared<stage::MarkerFrame>();
    frame->source = options_.id;
    frame->sequence = seq;
    frame->device_time_us = static_cast<std::int64_t>(mp->hub_time_us);
    frame->host_receipt_ns = receipt;
    if (mp->flags & hub::MarkerPacket::kFlagTriggered) frame->trigger_count = mp->trigger_count;
    frame->markers.reserve(mp->markers.size());
    for (const auto& m : mp->markers) frame->markers.push_back(hub::to_stage_marker(m));
    health_.on_frame(receipt);
    if (on_frame_) {
      try {
        on_frame_(std::move(frame));
      } catch (const std::exception& e) {  // never let a consumer's exception kill the thread
        health_.on_error(std::string("frame callback threw: ") + e.what());
      }
    }
    return;
  }
  std::visit(
      [&](const auto& m) {
        using T = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<T, hub::Identify>) {
          {
            std::lock_guard lock(info_mutex_);
            identity_ = m;
          }
          if (pending_.active && pending_.type == hub::MsgType::kHello) pending_.done = true;
        } else if constexpr (std::is_same_v<T, hub::Ack>) {
          if (pending_.active && m.command_seq == pending_.seq) pending_.done = true;
        } else if constexpr (std::is_same_v<T, hub::ErrorReply>) {
          const std::string text = transport_->describe() + ": hub refused " +
                                   hub::to_string(m.command) + ": " + m.message;
          if (pending_.active && m.command_seq == pending_.seq) {
            pending_.done = true;
            pending_.result = {m.code == hub::ErrorCode::kBadArgument
                                   ? Status::Code::kInvalidArgument
                                   : Status::Code::kIo,
                               text};
          } else {
            logger()->warn("{}: {}", options_.id, text);
            health_.on_error(text);
          }
        } else if constexpr (std::is_same_v<T, hub::TimeSyncReply>) {
          const std::int64_t now = now_us();
          const auto sent = static_cast<std::int64_t>(m.host_time_us);
          const std::int64_t rtt = now - sent;
          if (rtt >= 0) {
            rtt_us_ = rtt;
            clock_offset_us_ = static_cast<std::int64_t>(m.hub_time_us) - (sent + rtt / 2);
          }
        } else if constexpr (std::is_same_v<T, hub::Telemetry>) {
          health_.set_counter("hub_temperature_centi_c",
                              static_cast<std::uint64_t>(std::max<int>(0, m.temperature_centi_c)));
          health_.set_counter("hub_queue_fill_pct", m.queue_fill_pct);
          health_.set_counter("hub_dropped_frames", m.dropped_frames);
        } else {
          logger()->debug("{}: unexpected {} from hub", options_.id,
                          hub::to_string(hub::type_of(m)));
        }
      },
      p.message);
}

void HubMarkerSource::stop() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard lock(stop_mutex_);
    stop_ = true;
  }
  stop_cv_.notify_all();
  thread_.join();
  if (health_.state() == DeviceState::kStreaming) {
    // Best effort: a hub that is gone cannot be told to stop.
    if (Status s = command(hub::Stop{}); !s)
      logger()->debug("{}: stop: {}", options_.id, s.message());
    health_.set_state(DeviceState::kOpen);
  }
}

void HubMarkerSource::close() {
  stop();
  if (opened_) transport_->disconnect();
  opened_ = false;
  health_.set_state(DeviceState::kClosed);
}

Health HubMarkerSource::health() const {
  Health h = health_.snapshot();
  h.counters["clock_offset_us"] = static_cast<std::uint64_t>(clock_offset_us_.load());
  h.counters["round_trip_us"] = static_cast<std::uint64_t>(rtt_us_.load());
  return h;
}

DeviceInfo HubMarkerSource::info() const {
  DeviceInfo d;
  d.backend = options_.backend;
  d.id = options_.id;
  d.details["transport"] = transport_->describe();
  std::lock_guard lock(info_mutex_);
  if (identity_) {
    d.model = identity_->model;
    d.serial = identity_->serial;
    d.firmware = std::to_string(identity_->fw_major) + "." + std::to_string(identity_->fw_minor) +
                 "." + std::to_string(identity_->fw_patch);
    d.details["protocol"] = std::to_string(identity_->version);
    d.details["max_rate_hz"] = std::to_string(identity_->max_rate_mhz / 1000.0);
    d.details["max_markers"] = std::to_string(identity_->max_markers);
  }
  return d;
}

}  // namespace toonstage::drivers
