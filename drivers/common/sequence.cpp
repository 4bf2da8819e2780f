#include "drivers/common/sequence.hpp"

namespace toonstage::drivers {

SequenceTracker::Result SequenceTracker::observe(std::uint64_t seq) {
  Result r;
  if (!started_) {
    started_ = true;
    highest_ = seq;
    first_ = seq;
    seen_.reset();
    seen_.set(seq % kWindow);
    return r;
  }
  if (seq > highest_) {
    const std::uint64_t missed = seq - highest_ - 1;
    if (missed >= kWindow) {
      seen_.reset();
    } else {
      for (std::uint64_t s = highest_ + 1; s < seq; ++s) seen_.reset(s % kWindow);
    }
    seen_.set(seq % kWindow);
    highest_ = seq;
    drops_ += missed;
    r.verdict = missed == 0 ? Verdict::kNext : Verdict::kGap;
    r.missed = missed;
    return r;
  }
  if (highest_ - seq >= kWindow) {
    ++stale_;
    r.verdict = Verdict::kStale;
    return r;
  }
  if (seen_.test(seq % kWindow)) {
    ++duplicates_;
    r.verdict = Verdict::kDuplicate;
    return r;
  }
  seen_.set(seq % kWindow);
  if (seq > first_) --drops_;  // it was counted missing; before the first frame it was not
  ++late_;
  r.verdict = Verdict::kLate;
  return r;
}

void SequenceTracker::reset() {
  started_ = false;
  highest_ = 0;
  seen_.reset();
}

std::uint64_t CounterUnwrapper::unwrap(std::uint32_t raw) {
  if (!started_) {
    started_ = true;
    last_raw_ = raw;
    value_ = raw;
    return static_cast<std::uint64_t>(value_);
  }
  value_ += static_cast<std::int32_t>(raw - last_raw_);
  last_raw_ = raw;
  if (value_ < 0) value_ = 0;
  return static_cast<std::uint64_t>(value_);
}

}  // namespace toonstage::drivers
