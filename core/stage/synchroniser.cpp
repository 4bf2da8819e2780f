#include "core/stage/synchroniser.hpp"

#include <algorithm>
#include <cstdlib>
#include <limits>

namespace toonstage::stage {
namespace {
constexpr std::size_t kMaxPulses = 1024;
}

Synchroniser::Synchroniser(SynchroniserOptions options)
    : options_(std::move(options)), marker_clock_(options_.clock_window) {
  stats_.cameras.resize(options_.cameras.size());
  cameras_.reserve(options_.cameras.size());
  for (std::size_t i = 0; i < options_.cameras.size(); ++i) {
    CameraState c{
        ClockFit(options_.clock_window), {}, std::numeric_limits<Nanos>::min(), false, 0, {}};
    if (i < options_.camera_clocks.size()) c.device = options_.camera_clocks[i];
    cameras_.push_back(std::move(c));
    camera_index_[options_.cameras[i]] = i;
  }
}

void Synchroniser::push_sync(const SyncPulse& pulse) {
  ++stats_.sync_pulses;
  pulses_[pulse.count] = pulse.edge_time_ns;
  while (pulses_.size() > kMaxPulses) pulses_.erase(pulses_.begin());
}

void Synchroniser::push_markers(std::shared_ptr<const MarkerFrame> frame) {
  ++stats_.marker_frames;
  const std::uint64_t seq = frame->sequence;
  // A counter that falls back further than any reordering could is a new stream (a replugged or
  // power-cycled device restarts its frame counter): what is pending goes out first, then the
  // sequence bookkeeping starts over. Without this every later frame would count as late.
  if (markers_started_ && seq + kReorderWindow < last_marker_sequence_) {
    ++stats_.marker_restarts;
    while (!pending_.empty()) emit_front(frame->host_receipt_ns, restarted_);
    emitted_any_ = false;
    markers_started_ = false;
    last_marker_sequence_ = 0;
  }
  // Late or duplicate relative to what was already emitted or is pending.
  if (emitted_any_ && seq <= last_emitted_sequence_) {
    ++stats_.marker_late;
    return;
  }
  for (const auto& p : pending_) {
    if (p.frame.markers->sequence == seq) {
      ++stats_.marker_duplicates;
      return;
    }
  }
  if (markers_started_ && seq > last_marker_sequence_ + 1)
    stats_.marker_drops += seq - last_marker_sequence_ - 1;
  if (!markers_started_ || seq > last_marker_sequence_) last_marker_sequence_ = seq;
  markers_started_ = true;

  Pending p;
  p.receipt = frame->host_receipt_ns;
  p.trigger = frame->trigger_count;
  p.frame.capture_time_ns = marker_capture(*frame);
  p.frame.cameras.resize(cameras_.size());
  p.frame.stamps.receipt = frame->host_receipt_ns;
  p.frame.stamps.capture = p.frame.capture_time_ns;
  p.frame.markers = std::move(frame);
  // Keep pending ordered by sequence (a late-but-not-emitted frame slots in).
  auto pos = std::find_if(pending_.begin(), pending_.end(),
                          [&](const Pending& q) { return q.frame.markers->sequence > seq; });
  const auto inserted = pending_.insert(pos, std::move(p));
  // Camera frames that arrived first.
  for (std::size_t c = 0; c < cameras_.size(); ++c) {
    auto& buf = cameras_[c].buffer;
    for (auto it = buf.begin(); it != buf.end(); ++it) {
      if (inserted->frame.cameras[c]) break;
      const bool by_trigger = inserted->trigger && it->second->trigger_count &&
                              *it->second->trigger_count == *inserted->trigger;
      const bool by_time =
          !(inserted->trigger && it->second->trigger_count) &&
          std::abs(it->first - inserted->frame.capture_time_ns) <= options_.match_tolerance_ns;
      if (by_trigger || by_time) {
        inserted->frame.cameras[c] = it->second;
        ++(by_trigger ? stats_.cameras[c].matched_by_trigger : stats_.cameras[c].matched_by_time);
        buf.erase(it);
        break;
      }
    }
  }
}

Nanos Synchroniser::marker_capture(const MarkerFrame& f) {
  const Nanos device = f.device_time_us * 1000;
  if (!options_.marker_clock.host_clock) marker_clock_.add(device, f.host_receipt_ns);
  if (f.trigger_count) {  // the sync edge's own timestamp is the best there is
    auto it = pulses_.find(*f.trigger_count);
    if (it != pulses_.end()) return it->second;
  }
  if (options_.marker_clock.host_clock) return device;
  return marker_clock_.to_host(device) - options_.marker_clock.latency_ns;
}

Nanos Synchroniser::camera_capture(std::size_t cam, const CameraFrame& f) {
  auto& c = cameras_[cam];
  if (!c.device.host_clock) c.clock.add(f.device_time_ns, f.host_receipt_ns);
  if (f.trigger_count) {
    auto it = pulses_.find(*f.trigger_count);
    if (it != pulses_.end()) return it->second;
  }
  if (c.device.host_clock) return f.device_time_ns;
  return c.clock.to_host(f.device_time_ns) - c.device.latency_ns;
}

bool Synchroniser::try_attach(std::size_t cam, Nanos capture,
                              const std::shared_ptr<const CameraFrame>& f) {
  // By trigger counter first.
  if (f->trigger_count) {
    for (auto& p : pending_) {
      if (p.trigger && *p.trigger == *f->trigger_count) {
        if (p.frame.cameras[cam]) return false;  // slot taken: a duplicate trigger
        p.frame.cameras[cam] = f;
        ++stats_.cameras[cam].matched_by_trigger;
        return true;
      }
    }
  }
  // Else the nearest pending marker frame in time, within tolerance, with a free slot.
  Pending* best = nullptr;
  Nanos best_d = options_.match_tolerance_ns + 1;
  for (auto& p : pending_) {
    if (p.frame.cameras[cam] || (p.trigger && f->trigger_count)) continue;
    const Nanos d = std::abs(p.frame.capture_time_ns - capture);
    if (d < best_d) {
      best_d = d;
      best = &p;
    }
  }
  if (!best) return false;
  best->frame.cameras[cam] = f;
  ++stats_.cameras[cam].matched_by_time;
  return true;
}

void Synchroniser::push_camera(std::shared_ptr<const CameraFrame> frame) {
  auto idx = camera_index_.find(frame->camera);
  if (idx == camera_index_.end()) {
    ++stats_.unknown_camera;
    return;
  }
  const std::size_t cam = idx->second;
  auto& c = cameras_[cam];
  auto& st = stats_.cameras[cam];
  ++st.frames;
  if (c.started && frame->sequence <= c.last_sequence) {
    ++st.duplicates;
    return;
  }
  if (c.started && frame->sequence > c.last_sequence + 1)
    st.drops += frame->sequence - c.last_sequence - 1;
  c.started = true;
  c.last_sequence = frame->sequence;

  const Nanos capture = camera_capture(cam, *frame);
  c.newest_capture = std::max(c.newest_capture, capture);
  if (emitted_any_ && capture < last_emitted_capture_ - options_.match_tolerance_ns) {
    ++st.late;  // its marker frame has gone already
    return;
  }
  if (try_attach(cam, capture, frame)) return;
  c.buffer.emplace_back(capture, std::move(frame));
  if (c.buffer.size() > options_.max_camera_buffer) {
    c.buffer.pop_front();
    ++st.unmatched;
  }
}

void Synchroniser::emit_front(Nanos now, std::vector<StageFrame>& out) {
  Pending p = std::move(pending_.front());
  pending_.pop_front();
  p.frame.index = next_index_++;
  p.frame.stamps.synchronised = now;
  emitted_any_ = true;
  last_emitted_sequence_ = p.frame.markers->sequence;
  last_emitted_capture_ = p.frame.capture_time_ns;
  ++stats_.stage_frames;
  // Camera frames too old for anything still to come are unmatched.
  for (std::size_t c = 0; c < cameras_.size(); ++c) {
    auto& buf = cameras_[c].buffer;
    while (!buf.empty() &&
           buf.front().first < last_emitted_capture_ - options_.match_tolerance_ns) {
      buf.pop_front();
      ++stats_.cameras[c].unmatched;
    }
  }
  out.push_back(std::move(p.frame));
}

std::vector<StageFrame> Synchroniser::poll(Nanos now) {
  std::vector<StageFrame> out = std::move(restarted_);
  restarted_.clear();
  while (!pending_.empty()) {
    const Pending& p = pending_.front();
    bool ready = now - p.receipt >= options_.max_wait_ns;
    if (!ready) {
      // Complete when every camera has a frame in its slot or has moved past this instant.
      ready = true;
      for (std::size_t c = 0; c < cameras_.size(); ++c) {
        if (p.frame.cameras[c]) continue;
        if (cameras_[c].newest_capture <= p.frame.capture_time_ns + options_.match_tolerance_ns) {
          ready = false;
          break;
        }
      }
    }
    if (!ready && pending_.size() > options_.max_pending) {
      ++stats_.overflow;
      ready = true;
    }
    if (!ready) break;
    emit_front(now, out);
  }
  return out;
}

std::vector<StageFrame> Synchroniser::flush(Nanos now) {
  std::vector<StageFrame> out = std::move(restarted_);
  restarted_.clear();
  while (!pending_.empty()) emit_front(now, out);
  return out;
}

}  // namespace toonstage::stage
