#include <gtest/gtest.h>

#include <thread>

#include "firmware-host/daemon/bounded_queue.hpp"
#include "firmware-host/daemon/broadcaster.hpp"
#include "firmware-host/daemon/latency_stats.hpp"

using namespace toonstage::host;
using namespace std::chrono_literals;

TEST(BoundedQueue, DropsOldestAndCounts) {
  BoundedQueue<int> q(3);
  for (int i = 0; i < 5; ++i) q.push(i);
  const auto c = q.counters();
  EXPECT_EQ(c.pushed, 5u);
  EXPECT_EQ(c.dropped, 2u);
  EXPECT_EQ(c.depth, 3u);
  EXPECT_EQ(*q.try_pop(), 2);  // 0 and 1 went
  EXPECT_EQ(*q.try_pop(), 3);
  EXPECT_EQ(*q.try_pop(), 4);
  EXPECT_FALSE(q.try_pop().has_value());
}

TEST(BoundedQueue, CloseWakesConsumerAndRefusesPush) {
  BoundedQueue<int> q(2);
  std::thread t([&] {
    std::this_thread::sleep_for(20ms);
    q.close();
  });
  EXPECT_FALSE(q.pop(5s).has_value());
  t.join();
  EXPECT_FALSE(q.push(1));
  EXPECT_TRUE(q.closed());
}

TEST(BoundedQueue, ItemsQueuedBeforeCloseStillDrain) {
  BoundedQueue<int> q(4);
  q.push(7);
  q.close();
  EXPECT_EQ(*q.pop(0ms), 7);
  EXPECT_FALSE(q.pop(0ms).has_value());
}

TEST(LatencyStats, NearestRankPercentiles) {
  LatencyStats s(1000);
  for (int i = 1; i <= 1000; ++i) s.add(i * 1000000LL);  // 1..1000 ms
  const auto m = s.summary();
  EXPECT_EQ(m.count, 1000u);
  EXPECT_NEAR(m.p50_ms, 501, 1);
  EXPECT_NEAR(m.p99_ms, 991, 1);
  EXPECT_NEAR(m.p999_ms, 1000, 1);
  EXPECT_NEAR(m.sum_s, 500.5, 1e-6);
}

TEST(LatencyStats, WindowKeepsTheNewest) {
  LatencyStats s(10);
  for (int i = 0; i < 100; ++i) s.add(1000000);
  for (int i = 0; i < 10; ++i) s.add(5000000);
  EXPECT_DOUBLE_EQ(s.summary().p50_ms, 5.0);
  EXPECT_EQ(s.summary().count, 110u);
}

namespace {
Message text(std::string s) {
  auto m = std::make_shared<OutMessage>();
  m->bytes = std::move(s);
  return m;
}
}  // namespace

TEST(Broadcaster, SlowClientLosesOnlyItsOwnOldestMessages) {
  Broadcaster b(4, 2);
  auto fast = b.subscribe(false);
  auto slow = b.subscribe(false);
  for (int i = 0; i < 10; ++i) {
    b.publish(text(std::to_string(i)));
    ASSERT_EQ((*fast->queue().try_pop())->bytes, std::to_string(i));
  }
  // The slow one kept the two newest and lost eight.
  EXPECT_EQ((*slow->queue().try_pop())->bytes, "8");
  EXPECT_EQ((*slow->queue().try_pop())->bytes, "9");
  EXPECT_EQ(b.client_drops(), 8u);
}

TEST(Broadcaster, ClientLimitAndReplayAndUnsubscribe) {
  Broadcaster b(2, 4);
  b.publish(text("latest"));
  auto a = b.subscribe(true);
  ASSERT_TRUE(a);
  EXPECT_EQ((*a->queue().try_pop())->bytes, "latest");
  auto c = b.subscribe(false);
  ASSERT_TRUE(c);
  EXPECT_EQ(b.subscribe(false), nullptr);
  EXPECT_EQ(b.rejected(), 1u);
  c.reset();
  EXPECT_EQ(b.clients(), 1u);
  EXPECT_NE(b.subscribe(false), nullptr);
}

TEST(Broadcaster, CloseAllEndsClientStreams) {
  Broadcaster b(2, 4);
  auto a = b.subscribe(false);
  b.close_all();
  EXPECT_TRUE(a->queue().closed());
  EXPECT_EQ(b.subscribe(false), nullptr);
}
