#pragma once
// Drop / duplicate / late accounting from a device's frame counter, exact for any mix of losses,
// repeats and reorderings within a window of kWindow frames: a counter skipped counts as a drop
// until (if ever) it arrives late, and then it becomes a late frame instead.
#include <bitset>
#include <cstdint>

namespace toonstage::drivers {

class SequenceTracker {
 public:
  static constexpr std::uint64_t kWindow = 1024;
  enum class Verdict {
    kFirst,      // first frame since reset
    kNext,       // the expected next counter
    kGap,        // newer than expected: `missed` counters skipped (counted as drops)
    kLate,       // an older counter not seen before: delivered late (one drop taken back)
    kDuplicate,  // already seen: do not deliver
    kStale,      // older than the window: cannot tell, do not deliver
  };
  struct Result {
    Verdict verdict = Verdict::kFirst;
    std::uint64_t missed = 0;
    bool deliver() const { return verdict != Verdict::kDuplicate && verdict != Verdict::kStale; }
  };

  Result observe(std::uint64_t seq);
  // Forgets the window (a new session: the device restarted its counter); counts are kept.
  void reset();
  std::uint64_t drops() const { return drops_; }
  std::uint64_t late() const { return late_; }
  std::uint64_t duplicates() const { return duplicates_; }
  std::uint64_t stale() const { return stale_; }
  std::uint64_t highest() const { return highest_; }

 private:
  bool started_ = false;
  std::uint64_t highest_ = 0;
  std::uint64_t first_ = 0;
  std::bitset<kWindow> seen_;  // seen_[s % kWindow] for s in (highest_ - kWindow, highest_]
  std::uint64_t drops_ = 0, late_ = 0, duplicates_ = 0, stale_ = 0;
};

// Extends a wrapping 32-bit device counter to 64 bits (assumes < 2^31 frames between two reads).
class CounterUnwrapper {
 public:
  std::uint64_t unwrap(std::uint32_t raw);
  void reset() { started_ = false; }

 private:
  bool started_ = false;
  std::uint32_t last_raw_ = 0;
  std::int64_t value_ = 0;
};

}  // namespace toonstage::drivers
