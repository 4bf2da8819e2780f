#pragma once
// Fits a device clock to the host clock: host = offset + (1 + drift) * device, from pairs of
// (device timestamp, host arrival time). Arrival is capture plus a non-negative transport delay,
// so the fit is the lower envelope of the pairs: the slope by least squares over a sliding window
// (delay jitter averages out), the offset from the least-delayed sample (delays only add).
// A step of the device clock (a replugged hub restarts at 0) restarts the fit.
#include <cstddef>
#include <cstdint>
#include <deque>

#include "core/stage/frames.hpp"

namespace toonstage::stage {

class ClockFit {
 public:
  // `window`: samples kept; `step_ns`: a jump of the residual larger than this restarts the fit.
  explicit ClockFit(std::size_t window = 512, Nanos step_ns = 1'000'000'000);

  void add(Nanos device_ns, Nanos host_ns);
  void reset();
  std::size_t samples() const { return samples_.size(); }
  // Usable once two samples span at least 1 ms of device time.
  bool ready() const;
  // Device time -> host time. Before ready(): the latest sample's offset.
  Nanos to_host(Nanos device_ns) const;
  double drift_ppm() const { return (slope_ - 1.0) * 1e6; }
  // host - device at the newest sample's device time.
  Nanos offset_ns() const;
  // Median transport delay above the envelope over the window (jitter indicator), ns.
  double median_delay_ns() const;
  std::uint64_t restarts() const { return restarts_; }

 private:
  void refit();
  struct Sample {
    Nanos device, host;
  };
  std::size_t window_;
  Nanos step_ns_;
  std::deque<Sample> samples_;
  double slope_ = 1.0;
  double intercept_ = 0.0;  // host - slope * (device - device0), relative to device0_
  Nanos device0_ = 0;
  std::uint64_t restarts_ = 0;
};

}  // namespace toonstage::stage
