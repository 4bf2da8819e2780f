// The scheduling hints of core/common/thread_priority.hpp, checked against what the kernel
// reports for the thread (/proc/thread-self/sched), not against the return value alone.
#include "core/common/thread_priority.hpp"

#include <gtest/gtest.h>

#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <fstream>
#include <optional>
#include <string>
#include <thread>

namespace toonstage {
namespace {

int own_niceness() {
  return getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)));
}

// se.slice of the calling thread in ns, when the kernel shows it (EEVDF, Linux >= 6.6).
std::optional<long long> own_slice_ns() {
  std::ifstream in("/proc/thread-self/sched");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("se.slice", 0) != 0) continue;
    const auto colon = line.find(':');
    if (colon == std::string::npos) return std::nullopt;
    return std::stoll(line.substr(colon + 1));
  }
  return std::nullopt;
}

TEST(ThreadPriority, NicenessIsPerThread) {
  int inside = 0;
  std::thread t([&] {
    ASSERT_TRUE(set_thread_niceness(kBestEffortNiceness));
    inside = own_niceness();
  });
  t.join();
  EXPECT_EQ(inside, kBestEffortNiceness);
  EXPECT_EQ(own_niceness(), 0) << "the calling thread must keep its own niceness";
}

TEST(ThreadPriority, ASliceRequestSetsTheSliceAndKeepsTheNiceness) {
  bool granted = false;
  std::optional<long long> before, after;
  int nice_after = -100;
  std::thread t([&] {
    ASSERT_TRUE(set_thread_niceness(5));
    before = own_slice_ns();
    granted = request_thread_slice(kLatencyCriticalSlice);
    after = own_slice_ns();
    nice_after = own_niceness();
  });
  t.join();
  if (!granted) GTEST_SKIP() << "this kernel refuses sched_setattr with a slice";
  EXPECT_EQ(nice_after, 5) << "the request must not reset the thread's niceness";
  if (!after) GTEST_SKIP() << "this kernel does not show se.slice in /proc/thread-self/sched";
  EXPECT_EQ(*after, kLatencyCriticalSlice.count()) << "slice before the request: " << *before;
}

TEST(ThreadPriority, LatencyCriticalIsRealtimeWhenAllowedAndUndone) {
  LatencyScheduling got{};
  int policy_during = -1, prio_during = -1, policy_after = -1, policy_zero = -1;
  std::thread t([&] {
    got = make_thread_latency_critical(10);
    sched_param sp{};
    pthread_getschedparam(pthread_self(), &policy_during, &sp);
    prio_during = sp.sched_priority;
    make_thread_normal();
    pthread_getschedparam(pthread_self(), &policy_after, &sp);
    make_thread_latency_critical(0);  // 0: never real-time
    pthread_getschedparam(pthread_self(), &policy_zero, &sp);
  });
  t.join();
  EXPECT_EQ(policy_after & ~SCHED_RESET_ON_FORK, SCHED_OTHER);
  EXPECT_EQ(policy_zero & ~SCHED_RESET_ON_FORK, SCHED_OTHER);
  if (got != LatencyScheduling::kRealtime)
    GTEST_SKIP() << "SCHED_FIFO refused here (no CAP_SYS_NICE, RLIMIT_RTPRIO 0)";
  EXPECT_EQ(policy_during & ~SCHED_RESET_ON_FORK, SCHED_FIFO);
  EXPECT_EQ(prio_during, 10);
}

}  // namespace
}  // namespace toonstage
