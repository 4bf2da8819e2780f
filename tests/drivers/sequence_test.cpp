#include "drivers/common/sequence.hpp"

#include <gtest/gtest.h>

namespace toonstage::drivers {
namespace {

TEST(SequenceTracker, CountsGapsLateAndDuplicatesExactly) {
  SequenceTracker t;
  using V = SequenceTracker::Verdict;
  EXPECT_EQ(t.observe(10).verdict, V::kFirst);
  EXPECT_EQ(t.observe(11).verdict, V::kNext);
  auto r = t.observe(14);  // 12, 13 missing
  EXPECT_EQ(r.verdict, V::kGap);
  EXPECT_EQ(r.missed, 2u);
  EXPECT_EQ(t.drops(), 2u);
  EXPECT_EQ(t.observe(12).verdict, V::kLate);  // reordered: no longer a drop
  EXPECT_EQ(t.drops(), 1u);
  EXPECT_EQ(t.late(), 1u);
  EXPECT_EQ(t.observe(12).verdict, V::kDuplicate);
  EXPECT_EQ(t.observe(14).verdict, V::kDuplicate);
  EXPECT_FALSE(t.observe(11).deliver());
  EXPECT_EQ(t.duplicates(), 3u);
  EXPECT_EQ(t.observe(14 + SequenceTracker::kWindow + 5).verdict, V::kGap);
  EXPECT_EQ(t.observe(13).verdict, V::kStale);
  EXPECT_EQ(t.drops(), 1u + SequenceTracker::kWindow + 4);
}

TEST(CounterUnwrapper, ExtendsAcrossTheWrap) {
  CounterUnwrapper u;
  EXPECT_EQ(u.unwrap(0xFFFFFFFEu), 0xFFFFFFFEull);
  EXPECT_EQ(u.unwrap(0xFFFFFFFFu), 0xFFFFFFFFull);
  EXPECT_EQ(u.unwrap(0u), 0x100000000ull);
  EXPECT_EQ(u.unwrap(3u), 0x100000003ull);
  EXPECT_EQ(u.unwrap(1u), 0x100000001ull);  // a late one stays behind
}

}  // namespace
}  // namespace toonstage::drivers
