#include "core/stage/frames.hpp"

#include <ctime>

namespace toonstage::stage {

Nanos monotonic_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<Nanos>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace toonstage::stage
