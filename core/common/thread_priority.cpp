#include "core/common/thread_priority.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdint>

namespace toonstage {

namespace {

// The kernel's struct sched_attr (include/uapi/linux/sched/types.h, SCHED_ATTR_SIZE_VER0):
// glibc 2.36 has no wrapper for sched_setattr, and including the uapi header beside <sched.h>
// clashes on some systems.
struct SchedAttr {
  std::uint32_t size;
  std::uint32_t sched_policy;
  std::uint64_t sched_flags;
  std::int32_t sched_nice;
  std::uint32_t sched_priority;
  std::uint64_t sched_runtime;
  std::uint64_t sched_deadline;
  std::uint64_t sched_period;
};
static_assert(sizeof(SchedAttr) == 48, "SCHED_ATTR_SIZE_VER0");

}  // namespace

bool set_thread_niceness(int nice) {
  // PRIO_PROCESS with a thread id addresses that one thread on Linux.
  const auto tid = static_cast<id_t>(syscall(SYS_gettid));
  return setpriority(PRIO_PROCESS, tid, nice) == 0;
}

bool request_thread_slice(std::chrono::nanoseconds slice) {
#ifdef SYS_sched_setattr
  SchedAttr attr{};
  attr.size = sizeof attr;
  attr.sched_policy = SCHED_OTHER;
  // The call sets the nice value too (SCHED_FLAG_KEEP_PARAMS would also keep the old slice).
  errno = 0;
  const auto tid = static_cast<id_t>(syscall(SYS_gettid));
  const int nice = getpriority(PRIO_PROCESS, tid);
  if (errno != 0) return false;
  attr.sched_nice = nice;
  attr.sched_runtime = static_cast<std::uint64_t>(slice.count());
  return syscall(SYS_sched_setattr, 0, &attr, 0) == 0;
#else
  (void)slice;
  return false;
#endif
}

namespace {
std::atomic<int> g_latency_priority{0};
}  // namespace

void set_latency_critical_priority(int priority) {
  g_latency_priority.store(priority, std::memory_order_relaxed);
}

int latency_critical_priority() {
  return g_latency_priority.load(std::memory_order_relaxed);
}

LatencyScheduling make_thread_latency_critical(int realtime_priority) {
  if (realtime_priority > 0) {
    sched_param sp{};
    sp.sched_priority = std::min(realtime_priority, sched_get_priority_max(SCHED_FIFO));
    if (pthread_setschedparam(pthread_self(), SCHED_FIFO | SCHED_RESET_ON_FORK, &sp) == 0)
      return LatencyScheduling::kRealtime;
  }
  return request_thread_slice(kLatencyCriticalSlice) ? LatencyScheduling::kShortSlice
                                                     : LatencyScheduling::kNormal;
}

void make_thread_normal() {
  sched_param sp{};
  pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
  request_thread_slice(std::chrono::nanoseconds{0});  // 0: the kernel's default slice
}

}  // namespace toonstage
