#include "sim/hub/hub_emulator.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <optional>
#include <random>

#include "core/common/log.hpp"
#include "drivers/markers/hub/hub_protocol.hpp"

namespace toonstage::sim {
namespace hub = drivers::hub;
namespace {

auto logger() {
  return log::get("hub-emulator");
}

// Writes all bytes to a non-blocking socket, waiting for room; false when the host is gone or
// the emulator shuts down.
bool write_all(int fd, std::span<const std::uint8_t> bytes, const std::atomic<bool>& shutdown) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t w = ::send(fd, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
    if (w > 0) {
      done += static_cast<std::size_t>(w);
      continue;
    }
    if (w < 0 && errno == EINTR) continue;
    if (w < 0 && errno == EAGAIN) {
      if (shutdown.load()) return false;
      pollfd p{fd, POLLOUT, 0};
      ::poll(&p, 1, 10);
      continue;
    }
    return false;
  }
  return true;
}

bool writable(int fd) {
  pollfd p{fd, POLLOUT, 0};
  return ::poll(&p, 1, 0) == 1 && (p.revents & POLLOUT);
}

}  // namespace

MarkerModel joint_marker_model(motion::MotionClip clip, double scale) {
  auto shared = std::make_shared<const motion::MotionClip>(std::move(clip));
  return [shared, scale](double t, std::vector<stage::Marker>& out) {
    const auto& c = *shared;
    out.clear();
    if (c.frame_count() == 0) return;
    const auto f = static_cast<long long>(std::floor(t * c.rate())) % c.frame_count();
    const Eigen::MatrixX3d p = motion::joint_positions(c.skeleton, c.frame(static_cast<int>(f)));
    out.resize(static_cast<std::size_t>(p.rows()));
    for (Eigen::Index j = 0; j < p.rows(); ++j) {
      out[static_cast<std::size_t>(j)].id = static_cast<std::uint32_t>(j);
      out[static_cast<std::size_t>(j)].position = (p.row(j).transpose() * scale).cast<float>();
    }
  };
}

HubEmulator::HubEmulator(HubEmulatorOptions options) : options_(std::move(options)) {
  if (options_.faults.absent_at_start.count() > 0)
    unplugged_until_ =
        stage::monotonic_now_ns() + options_.faults.absent_at_start.count() * 1'000'000;
}

HubEmulator::~HubEmulator() {
  shutdown();
}

void HubEmulator::shutdown() {
  shutdown_ = true;
  if (thread_.joinable()) thread_.join();
}

HubEmulator::Counts HubEmulator::counts() const {
  std::lock_guard lock(mutex_);
  return counts_;
}

bool HubEmulator::present() const {
  std::lock_guard lock(mutex_);
  return stage::monotonic_now_ns() >= unplugged_until_;
}

std::int64_t HubEmulator::hub_time_us() const {
  const double host_us = static_cast<double>(stage::monotonic_now_ns()) / 1000.0;
  return options_.faults.clock_offset_us +
         static_cast<std::int64_t>(host_us * (1.0 + options_.faults.clock_drift_ppm * 1e-6));
}

Status HubEmulator::connect(int* host_fd) {
  if (!options_.markers) return {Status::Code::kInvalidArgument, "hub emulator: no marker model"};
  if (connected_) return {Status::Code::kBusy, "hub emulator " + options_.serial + ": in use"};
  {
    std::lock_guard lock(mutex_);
    if (stage::monotonic_now_ns() < unplugged_until_)
      return {Status::Code::kNotFound, "hub emulator " + options_.serial + ": unplugged"};
  }
  if (thread_.joinable()) thread_.join();
  int sv[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0)
    return {Status::Code::kIo, std::string("socketpair: ") + std::strerror(errno)};
  ::fcntl(sv[1], F_SETFL, ::fcntl(sv[1], F_GETFL) | O_NONBLOCK);
  *host_fd = sv[0];
  connected_ = true;
  thread_ = std::thread([this, fd = sv[1]] {
    session(fd);
    ::close(fd);
    connected_ = false;
  });
  return Status::ok();
}

void HubEmulator::session(int fd) {
  const auto& plan = options_.faults;
  hub::StreamDecoder decoder;
  std::uint16_t tx = 0;
  bool streaming = false;
  double rate = options_.default_rate_hz;
  hub::TriggerMode trigger = hub::TriggerMode::kFreeRun;
  std::uint32_t wire_frame = 0;  // restarts at 0 on every plug-in, like a power-cycled hub
  std::uint64_t stream_k = 0;
  std::int64_t stream_start_hub = 0;
  std::optional<std::vector<std::uint8_t>> held;
  std::mt19937_64 fault_rng(plan.seed);
  std::mt19937_64 noise_rng(options_.noise_seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> noise(
      0.0, options_.noise_stddev_m > 0 ? options_.noise_stddev_m : 1.0);
  std::vector<stage::Marker> markers;
  auto next_telemetry = std::chrono::steady_clock::now();
  const auto started = std::chrono::steady_clock::now();
  std::uint32_t queue_drops = 0;

  auto send = [&](const hub::Message& m) {
    return write_all(fd, hub::encode_frame(hub::Packet{tx++, m}), shutdown_);
  };
  auto reply_error = [&](const hub::Packet& p, hub::ErrorCode code, std::string msg) {
    std::lock_guard lock(mutex_);
    ++counts_.bad_commands;
    return hub::ErrorReply{hub::type_of(p.message), p.seq, code, std::move(msg)};
  };
  bool alive = true;
  auto handle = [&](hub::Packet&& p) {
    {
      std::lock_guard lock(mutex_);
      ++counts_.commands;
    }
    hub::Message reply = hub::Ack{hub::type_of(p.message), p.seq};
    std::visit(
        [&](auto& m) {
          using T = std::decay_t<decltype(m)>;
          if constexpr (std::is_same_v<T, hub::Hello>) {
            hub::Identify id;
            id.fw_major = options_.fw_major;
            id.fw_minor = options_.fw_minor;
            id.fw_patch = options_.fw_patch;
            id.capabilities = hub::kCapExternalTrigger | hub::kCapTriggerOut | hub::kCapTimeSync |
                              hub::kCapTelemetry | hub::kCapResiduals;
            id.max_rate_mhz = static_cast<std::uint32_t>(options_.max_rate_hz * 1000.0);
            id.max_markers = static_cast<std::uint16_t>(hub::kMaxMarkers);
            id.model = options_.model;
            id.serial = options_.serial;
            reply = id;
          } else if constexpr (std::is_same_v<T, hub::SetRate>) {
            const double hz = m.rate_mhz / 1000.0;
            if (streaming) {
              reply = reply_error(p, hub::ErrorCode::kBadState, "stop before changing the rate");
            } else if (hz < 1.0 || hz > options_.max_rate_hz) {
              reply = reply_error(p, hub::ErrorCode::kBadArgument,
                                  "rate " + std::to_string(hz) + " Hz out of range");
            } else {
              rate = hz;
            }
          } else if constexpr (std::is_same_v<T, hub::SetTrigger>) {
            trigger = m.mode;
          } else if constexpr (std::is_same_v<T, hub::Start>) {
            streaming = true;
            stream_k = 0;
            stream_start_hub = hub_time_us();
          } else if constexpr (std::is_same_v<T, hub::Stop>) {
            streaming = false;
          } else if constexpr (std::is_same_v<T, hub::TimeSync>) {
            reply = hub::TimeSyncReply{m.host_time_us, static_cast<std::uint64_t>(hub_time_us())};
          } else {
            reply = reply_error(
                p, hub::ErrorCode::kUnknownCommand,
                std::string(hub::to_string(hub::type_of(p.message))) + " is not a host command");
          }
        },
        p.message);
    if (!send(reply)) alive = false;
  };

  const double drift = 1.0 + plan.clock_drift_ppm * 1e-6;
  while (alive && !shutdown_) {
    // How long until the next frame is due (in host time).
    int wait_ms = 50;
    const bool exhausted = ended_ || (options_.max_frames && next_index_ >= options_.max_frames);
    if (streaming && !exhausted) {
      if (!options_.realtime) {
        wait_ms = 0;
      } else {
        const double due_hub =
            static_cast<double>(stream_start_hub) + static_cast<double>(stream_k) * 1e6 / rate;
        const double due_host_us = (due_hub - static_cast<double>(plan.clock_offset_us)) / drift;
        const double now_us = static_cast<double>(stage::monotonic_now_ns()) / 1000.0;
        wait_ms = std::max(0, static_cast<int>(std::ceil((due_host_us - now_us) / 1000.0)));
        wait_ms = std::min(wait_ms, 50);
      }
    }
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, wait_ms);
    if (r < 0 && errno != EINTR) break;
    if (r > 0 && (p.revents & POLLIN)) {
      std::uint8_t buf[1024];
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n == 0) break;  // host closed
      if (n > 0) {
        decoder.feed(std::span<const std::uint8_t>(buf, static_cast<std::size_t>(n)), handle,
                     [&](hub::DecodeError e, const std::string& msg, std::uint64_t off) {
                       logger()->warn("bad command at byte {}: {} ({})", off, hub::to_string(e),
                                      msg);
                       std::lock_guard lock(mutex_);
                       ++counts_.bad_commands;
                     });
      }
    } else if (r > 0 && (p.revents & (POLLHUP | POLLERR))) {
      break;
    }
    if (!alive) break;

    if (std::chrono::steady_clock::now() >= next_telemetry) {
      next_telemetry += options_.telemetry_interval;
      hub::Telemetry t;
      t.temperature_centi_c = 4150;
      t.queue_fill_pct = 0;
      t.dropped_frames = queue_drops;
      t.uptime_s = static_cast<std::uint32_t>(std::chrono::duration_cast<std::chrono::seconds>(
                                                  std::chrono::steady_clock::now() - started)
                                                  .count());
      if (!send(t)) break;
    }

    if (streaming && exhausted && held) {  // the end of the stream releases a held frame
      if (!write_all(fd, *held, shutdown_)) break;
      held.reset();
      std::lock_guard lock(mutex_);
      ++counts_.sent;
      --counts_.reordered;  // nothing overtook it: it arrives in order
    }
    if (!streaming || exhausted) continue;
    if (options_.realtime) {
      const double due_hub =
          static_cast<double>(stream_start_hub) + static_cast<double>(stream_k) * 1e6 / rate;
      if (static_cast<double>(hub_time_us()) < due_hub) continue;
    }
    // Generate frame stream_k.
    const double t = static_cast<double>(stream_k) / rate;
    if (options_.stop_when && options_.stop_when(t)) {
      ended_ = true;
      continue;
    }
    const std::uint64_t index = next_index_++;
    hub::MarkerPacket mp;
    mp.frame = wire_frame++;
    mp.hub_time_us =
        static_cast<std::uint64_t>(stream_start_hub) +
        static_cast<std::uint64_t>(std::llround(static_cast<double>(stream_k) * 1e6 / rate));
    ++stream_k;
    if (trigger != hub::TriggerMode::kFreeRun) {
      mp.flags |= hub::MarkerPacket::kFlagTriggered;
      mp.trigger_count = mp.frame;
    }
    options_.markers(t, markers);
    std::uint64_t occluded = 0;
    for (std::size_t i = 0; i < markers.size() && i < hub::kMaxMarkers; ++i) {
      hub::WireMarker w;
      w.id = static_cast<std::uint16_t>(markers[i].id);
      Eigen::Vector3d pos = markers[i].position.cast<double>();
      double residual = 0.0;
      if (options_.noise_stddev_m > 0) {
        const Eigen::Vector3d e(noise(noise_rng), noise(noise_rng), noise(noise_rng));
        pos += e;
        residual = e.norm();
      }
      if (options_.occlusion_prob > 0 && uni(noise_rng) < options_.occlusion_prob) {
        residual = -1.0;
        pos.setZero();
        ++occluded;
      }
      w.x = static_cast<float>(pos.x());
      w.y = static_cast<float>(pos.y());
      w.z = static_cast<float>(pos.z());
      w.residual = static_cast<float>(residual);
      mp.markers.push_back(w);
    }
    // One fault per frame, in this priority, so every fault has exactly one visible effect.
    auto pick = [&](const std::set<std::uint64_t>& set, double prob) {
      return set.count(index) > 0 || (prob > 0 && uni(fault_rng) < prob);
    };
    const bool drop = pick(plan.drop, plan.drop_prob);
    const bool corrupt = !drop && pick(plan.corrupt, plan.corrupt_prob);
    const bool reorder = !drop && !corrupt && !held && pick(plan.reorder, plan.reorder_prob);
    const bool dup = !drop && !corrupt && !reorder && pick(plan.duplicate, plan.duplicate_prob);
    std::vector<std::uint8_t> bytes;
    if (corrupt) {
      // Flip one payload bit before framing: the frame stays valid COBS, the CRC must catch it.
      auto raw = hub::serialize(hub::Packet{tx++, mp});
      const std::size_t payload = raw.size() - hub::kHeaderSize - hub::kCrcSize;
      raw[hub::kHeaderSize + index % payload] ^= static_cast<std::uint8_t>(1u << (index % 8));
      bytes = hub::cobs_encode(raw);
      bytes.push_back(0);
    } else {
      bytes = hub::encode_frame(hub::Packet{tx++, mp});
    }
    if (options_.realtime && !writable(fd)) {
      ++queue_drops;  // the host is not reading: the hub's queue overflows
      std::lock_guard lock(mutex_);
      ++counts_.queue_drops;
      ++counts_.generated;
      continue;
    }
    bool ok = true;
    std::uint64_t sent = 0;
    if (!drop) {
      if (reorder) {
        held = bytes;
      } else {
        ok = write_all(fd, bytes, shutdown_);
        sent += ok;
        if (ok && held && !corrupt) {  // overtaken only by a frame the host will see
          ok = write_all(fd, *held, shutdown_);
          sent += ok;
          held.reset();
        }
        if (ok && dup) {
          ok = write_all(fd, bytes, shutdown_);
          sent += ok;
        }
      }
    }
    bool unplug = false;
    std::chrono::milliseconds down{0};
    for (const auto& u : plan.unplug) {
      if (u.after_frame == index) {
        unplug = true;
        down = u.down;
      }
    }
    {
      std::lock_guard lock(mutex_);
      ++counts_.generated;
      counts_.sent += sent;
      counts_.occluded += occluded;
      if (drop) ++counts_.dropped;
      if (dup) ++counts_.duplicated;
      if (corrupt) ++counts_.corrupted;
      if (reorder) ++counts_.reordered;
      if (unplug && held) {  // the held-back frame dies with the link: it is a drop after all
        --counts_.reordered;
        ++counts_.dropped;
      }
      if (unplug) {
        ++counts_.unplugs;
        unplugged_until_ = stage::monotonic_now_ns() + down.count() * 1'000'000;
      }
    }
    if (!ok) break;
    if (unplug) {
      logger()->info("{}: unplugged for {} ms", options_.serial, down.count());
      // Close gracefully so what was sent before the unplug still arrives: closing with unread
      // input would make the kernel reset the socket and discard it, and the injected-fault
      // counts would no longer be exact.
      ::shutdown(fd, SHUT_WR);
      const auto limit = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
      while (std::chrono::steady_clock::now() < limit) {
        pollfd q{fd, POLLIN, 0};
        if (::poll(&q, 1, 20) <= 0) continue;
        std::uint8_t sink[512];
        if (::recv(fd, sink, sizeof sink, 0) <= 0) break;
      }
      break;
    }
  }
}

namespace {

class EmulatorOpener {
 public:
  explicit EmulatorOpener(std::shared_ptr<HubEmulator> e) : e_(std::move(e)) {}
  Status operator()(int* fd) const { return e_->connect(fd); }

 private:
  std::shared_ptr<HubEmulator> e_;
};

}  // namespace

std::unique_ptr<drivers::hub::HubTransport> make_emulator_transport(
    std::shared_ptr<HubEmulator> emulator) {
  return std::make_unique<drivers::hub::FdTransport>(EmulatorOpener(std::move(emulator)),
                                                     "hub emulator socketpair");
}

}  // namespace toonstage::sim
