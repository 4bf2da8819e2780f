#pragma once
// A bounded multi-producer queue between pipeline threads. When full, push() drops the OLDEST
// item and counts it: a producer (a driver callback, an upstream stage) never blocks, and a
// consumer that falls behind sees the newest frames. Storage is a fixed ring sized at
// construction, so the per-frame path never allocates here.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <vector>

namespace toonstage::host {

struct QueueCounters {
  std::uint64_t pushed = 0;
  std::uint64_t popped = 0;
  std::uint64_t dropped = 0;
  std::size_t depth = 0;
  std::size_t capacity = 0;
  std::size_t high_water = 0;
};

template <typename T>
class BoundedQueue {
 public:
  explicit BoundedQueue(std::size_t capacity) : ring_(capacity == 0 ? 1 : capacity) {}

  // Never blocks. Returns false when an older item had to be dropped to make room.
  bool push(T item) {
    bool dropped = false;
    {
      std::lock_guard lock(mutex_);
      if (closed_) return false;
      if (size_ == ring_.size()) {
        ring_[head_] = T{};
        head_ = (head_ + 1) % ring_.size();
        --size_;
        ++dropped_;
        dropped = true;
      }
      ring_[(head_ + size_) % ring_.size()] = std::move(item);
      ++size_;
      ++pushed_;
      if (size_ > high_water_) high_water_ = size_;
    }
    cv_.notify_one();
    return !dropped;
  }

  // Waits up to `timeout` for an item; nullopt on timeout or when closed and empty.
  template <typename Rep, typename Period>
  std::optional<T> pop(std::chrono::duration<Rep, Period> timeout) {
    std::unique_lock lock(mutex_);
    if (!cv_.wait_for(lock, timeout, [&] { return size_ > 0 || closed_; })) return std::nullopt;
    if (size_ == 0) return std::nullopt;
    T item = std::move(ring_[head_]);
    ring_[head_] = T{};
    head_ = (head_ + 1) % ring_.size();
    --size_;
    ++popped_;
    return item;
  }

  std::optional<T> try_pop() { return pop(std::chrono::nanoseconds(0)); }

  // Wakes every waiter; later pushes are refused, remaining items can still be popped.
  void close() {
    {
      std::lock_guard lock(mutex_);
      closed_ = true;
    }
    cv_.notify_all();
  }
  bool closed() const {
    std::lock_guard lock(mutex_);
    return closed_;
  }

  QueueCounters counters() const {
    std::lock_guard lock(mutex_);
    return {pushed_, popped_, dropped_, size_, ring_.size(), high_water_};
  }

 private:
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<T> ring_;
  std::size_t head_ = 0;
  std::size_t size_ = 0;
  bool closed_ = false;
  std::uint64_t pushed_ = 0, popped_ = 0, dropped_ = 0;
  std::size_t high_water_ = 0;
};

}  // namespace toonstage::host
