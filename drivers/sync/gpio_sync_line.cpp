#include <time.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "core/common/log.hpp"
#include "drivers/sync/sync_line.hpp"

namespace toonstage::drivers {
namespace {

auto logger() {
  return log::get("sync");
}

std::string err_text(int r) {
  return std::strerror(-r);
}

}  // namespace

GpioSyncLine::GpioSyncLine(GpioSyncOptions options, std::unique_ptr<GpioLineApi> api)
    : options_(std::move(options)), api_(std::move(api)) {}

GpioSyncLine::~GpioSyncLine() {
  close();
}

Status GpioSyncLine::request() {
  if (!api_) return {Status::Code::kUnsupported, options_.id + ": built without libgpiod"};
  const auto& st = options_.settings;
  const std::string where =
      options_.id + " (" + options_.chip + ":" + std::to_string(options_.line) + ")";
  const int r =
      st.mode == SyncMode::kOutput
          ? api_->request_output(options_.chip, options_.line, options_.consumer,
                                 st.active_low ? 1 : 0)
          : api_->request_edges(options_.chip, options_.line, options_.consumer, st.both_edges);
  if (r < 0) {
    const auto code = r == -ENOENT || r == -ENODEV  ? Status::Code::kNotFound
                      : r == -EBUSY                 ? Status::Code::kBusy
                      : r == -EACCES || r == -EPERM ? Status::Code::kPermission
                                                    : Status::Code::kIo;
    return {code,
            where + ": " + (r == -ENOENT ? std::string("no such GPIO chip or line") : err_text(r))};
  }
  requested_ = true;
  return Status::ok();
}

Status GpioSyncLine::open() {
  if (requested_) return Status::ok();
  if (options_.settings.rate_hz <= 0 || options_.settings.rate_hz > 10000)
    return {Status::Code::kInvalidArgument, options_.id + ": rate_hz out of (0, 10000]"};
  if (Status s = request(); !s) {
    health_.on_error(s.message());
    return s;
  }
  health_.set_state(DeviceState::kOpen);
  return Status::ok();
}

Status GpioSyncLine::configure(const SyncSettings& settings) {
  if (thread_.joinable()) return {Status::Code::kBusy, options_.id + ": configure while running"};
  const bool mode_changed = settings.mode != options_.settings.mode ||
                            settings.both_edges != options_.settings.both_edges;
  options_.settings = settings;
  if (requested_ && mode_changed) {  // the line must be re-requested in its new direction
    api_->release();
    requested_ = false;
    return open();
  }
  return Status::ok();
}

Status GpioSyncLine::start(SyncCallback on_pulse) {
  if (thread_.joinable()) return {Status::Code::kBusy, options_.id + ": already started"};
  if (Status s = open(); !s) return s;
  on_pulse_ = std::move(on_pulse);
  stop_ = false;
  health_.set_state(DeviceState::kStreaming);
  thread_ = std::thread(
      [this] { options_.settings.mode == SyncMode::kOutput ? run_output() : run_input(); });
  return Status::ok();
}

bool GpioSyncLine::sleep_until(stage::Nanos t) {
  // Absolute-time sleeps keep the pulse train's phase; short slices keep stop() prompt.
  for (;;) {
    if (stop_) return false;
    const stage::Nanos now = stage::monotonic_now_ns();
    if (now >= t) return true;
    const stage::Nanos until = std::min(t, now + 50'000'000);
    timespec ts{static_cast<time_t>(until / 1'000'000'000),
                static_cast<long>(until % 1'000'000'000)};
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
  }
}

Status GpioSyncLine::recover(const std::string& why) {
  logger()->warn("{}: {}; re-requesting the line", options_.id, why);
  health_.on_error(options_.id + ": " + why);
  health_.set_state(DeviceState::kReconnecting);
  api_->release();
  requested_ = false;
  options_.backoff.reset();
  while (!stop_) {
    if (!sleep_until(stage::monotonic_now_ns() + options_.backoff.next().count() * 1'000'000))
      break;
    if (request()) {
      health_.add_reconnect();
      health_.set_state(DeviceState::kStreaming);
      return Status::ok();
    }
  }
  return {Status::Code::kDisconnected, options_.id + ": stopped while reconnecting"};
}

void GpioSyncLine::run_output() {
  const auto& st = options_.settings;
  const double period = 1e9 / st.rate_hz;
  const auto width = static_cast<stage::Nanos>(std::min(st.pulse_width_us * 1000.0, period / 2));
  const int on = st.active_low ? 0 : 1, off = 1 - on;
  const stage::Nanos t0 = stage::monotonic_now_ns() + 1'000'000;
  std::uint64_t k = 0;
  while (!stop_) {
    const stage::Nanos due =
        t0 + static_cast<stage::Nanos>(std::llround(static_cast<double>(k) * period));
    if (!sleep_until(due)) break;
    // Woke more than a period late (VM timer jitter): skip the pulses that can no longer be on
    // time rather than bunch them up; count them.
    const stage::Nanos now = stage::monotonic_now_ns();
    const auto behind =
        static_cast<std::uint64_t>(std::floor(static_cast<double>(now - due) / period));
    if (behind > 0) {
      k += behind;
      missed_ += behind;
      health_.add_drops(behind);
      continue;
    }
    int r = api_->set_value(on);
    const stage::Nanos edge = stage::monotonic_now_ns();
    if (r >= 0 && sleep_until(edge + width)) r = api_->set_value(off);
    if (r < 0) {
      if (!recover("set value: " + err_text(r))) break;
      continue;
    }
    stage::SyncPulse p;
    p.line = options_.chip + ":" + std::to_string(options_.line);
    p.count = count_++;
    p.edge_time_ns = edge;
    p.host_receipt_ns = edge;
    p.rising = !st.active_low;
    health_.on_frame(edge);
    if (on_pulse_) on_pulse_(p);
    ++k;
  }
  if (requested_) api_->set_value(off);
}

void GpioSyncLine::run_input() {
  const auto& st = options_.settings;
  const double period = 1e9 / st.rate_hz;
  stage::Nanos last_rising = 0;
  while (!stop_) {
    int r = api_->wait_edge(100);
    if (r == 0) continue;
    GpioEdge e;
    if (r > 0) r = api_->read_edge(&e);
    if (r < 0) {
      if (!recover("edge: " + err_text(r))) break;
      last_rising = 0;
      continue;
    }
    const stage::Nanos receipt = stage::monotonic_now_ns();
    if (e.rising) {
      // A gap of more than 1.5 periods means edges were missed (generator or kernel FIFO).
      if (last_rising > 0) {
        const double gap = static_cast<double>(e.timestamp_ns - last_rising) / period;
        if (gap > 1.5) {
          const auto missed = static_cast<std::uint64_t>(std::llround(gap)) - 1;
          health_.add_drops(missed);
          count_ += missed;  // the counter tracks the generator's pulses, not ours
        }
      }
      last_rising = e.timestamp_ns;
    }
    if (!e.rising && !st.both_edges) continue;
    stage::SyncPulse p;
    p.line = options_.chip + ":" + std::to_string(options_.line);
    const std::uint64_t n = e.rising ? count_++ : count_.load();
    p.count = e.rising || n == 0 ? n : n - 1;
    p.edge_time_ns = e.timestamp_ns;
    p.host_receipt_ns = receipt;
    p.rising = e.rising;
    if (e.rising) health_.on_frame(receipt);
    if (on_pulse_) on_pulse_(p);
  }
}

void GpioSyncLine::stop() {
  if (!thread_.joinable()) return;
  stop_ = true;
  thread_.join();
  health_.set_state(requested_ ? DeviceState::kOpen : DeviceState::kClosed);
}

void GpioSyncLine::close() {
  stop();
  if (requested_) api_->release();
  requested_ = false;
  health_.set_state(DeviceState::kClosed);
}

Health GpioSyncLine::health() const {
  Health h = health_.snapshot();
  h.counters["pulses"] = count_.load();
  return h;
}

DeviceInfo GpioSyncLine::info() const {
  DeviceInfo d;
  d.backend = options_.backend;
  d.id = options_.id;
  d.model = api_ ? api_->chip_label() : "";
  d.details["chip"] = options_.chip;
  d.details["line"] = std::to_string(options_.line);
  d.details["mode"] = options_.settings.mode == SyncMode::kOutput ? "output" : "input";
  d.details["rate_hz"] = std::to_string(options_.settings.rate_hz);
  return d;
}

}  // namespace toonstage::drivers
