// The §3 stylizer at its defaults (the daemon's and the CLI's) on real CMU clips: limbs visibly
// squash and stretch, the root stays, and the lookahead is 3σ at the clip's rate.
#include <gtest/gtest.h>

#include "core/motion/bvh.hpp"
#include "core/stretch/stretch_clip.hpp"
#include "tests/support/test_data.hpp"

using namespace toonstage;

TEST(StylizerOnRealClips, DefaultsSquashAndStretchTheCmuJump) {
  const auto f = test::shared_data_file("bvh/cmu_02_04_jump.bvh");
  if (!f) GTEST_SKIP() << test::skip_reason();
  const motion::MotionClip clip = motion::read_bvh(*f);
  const stretch::StretchResult r = stretch::stretch_clip(clip, stretch::StretchParams{});
  EXPECT_GE(r.stats.bone_ratio_max, 1.2);  // visibly stretched ...
  EXPECT_LE(r.stats.bone_ratio_max, 3.0);  // ... and still a body
  EXPECT_LT(r.stats.bone_ratio_min, 0.9);  // squashed too
  EXPECT_NEAR(r.stats.bone_ratio_median, 1.0, 0.02);
  EXPECT_LT(r.stats.root_drift_max, 1.0);   // units: the root is held at its filtered path
  EXPECT_EQ(r.stats.lookahead_frames, 18);  // Frame Time .0083333: 3σ is 18 frames, not 19
  EXPECT_EQ(r.stats.failed_solves, 0);
}

TEST(StylizerOnRealClips, EveryClipStaysFiniteAndBounded) {
  for (const char* name : {"bvh/cmu_12_01_walk.bvh", "bvh/bvh_test1.bvh", "bvh/bvh_test3.bvh",
                           "bvh/standard_skeleton.bvh"}) {
    const auto f = test::shared_data_file(name);
    if (!f) GTEST_SKIP() << test::skip_reason();
    SCOPED_TRACE(name);
    const motion::MotionClip clip = motion::read_bvh(*f);
    const stretch::StretchResult r = stretch::stretch_clip(clip, stretch::StretchParams{});
    ASSERT_EQ(r.stretched.size(), static_cast<std::size_t>(clip.frame_count()));
    for (const auto& p : r.stretched) ASSERT_TRUE(p.allFinite());
    EXPECT_LE(r.stats.bone_ratio_max, 3.0);
    EXPECT_GT(r.stats.bone_ratio_min, 0.2);
  }
}
