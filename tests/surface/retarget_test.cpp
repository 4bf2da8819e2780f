#include "core/surface/retarget.hpp"

#include "core/motion/bvh.hpp"
#include "sim/performer/performer.hpp"
#include "tests/support/test_data.hpp"

#include <gtest/gtest.h>

using namespace toonstage;

TEST(Retarget, OntoItselfReproducesThePose) {
  const auto clip = sim::performer_motion(2.0, 30.0);
  surface::RetargetReport rep;
  const auto out = surface::retarget(clip, clip.skeleton, {}, &rep);
  EXPECT_EQ(rep.matched_joints, static_cast<int>(clip.skeleton.animated_joints().size()));
  EXPECT_NEAR(rep.translation_scale, 1.0, 1e-12);
  for (int t = 0; t < clip.frame_count(); ++t) {
    const auto a = motion::joint_positions(clip.skeleton, clip.frame(t));
    const auto b = motion::joint_positions(out.skeleton, out.frame(t));
    ASSERT_LT((a - b).cwiseAbs().maxCoeff(), 1e-9) << "frame " << t;
    if (t > 0) {
      // Euler channels stay continuous (no 360-degree or gimbal-branch jumps).
      ASSERT_LT((out.channels.row(t) - out.channels.row(t - 1)).cwiseAbs().maxCoeff(), 60.0);
    }
  }
}

TEST(Retarget, CmuClipDrivesThePerformerBoneByBone) {
  const auto file = test::shared_data_file("bvh/cmu_02_04_jump.bvh");
  if (!file) GTEST_SKIP() << test::skip_reason();
  const auto src = motion::read_bvh(*file);
  const auto target = sim::performer_skeleton();
  surface::RetargetReport rep;
  const auto out = surface::retarget(src, target, {}, &rep);
  EXPECT_EQ(rep.matched_joints, 31);
  EXPECT_NEAR(rep.translation_scale, 0.056, 0.01);  // cgspeed units are ~5.6 cm
  ASSERT_EQ(out.frame_count(), src.frame_count());
  // Every target bone points where the source's namesake bone points.
  const char* bones[][2] = {{"LeftUpLeg", "LeftLeg"},
                            {"LeftLeg", "LeftFoot"},
                            {"RightArm", "RightForeArm"},
                            {"Spine", "Spine1"},
                            {"LeftForeArm", "LeftHand"}};
  for (int t = 0; t < src.frame_count(); t += 37) {
    const auto ps = motion::joint_positions(src.skeleton, src.frame(t));
    const auto pt = motion::joint_positions(target, out.frame(t));
    for (const auto& b : bones) {
      const Eigen::Vector3d ds =
          (ps.row(src.skeleton.find(b[1])) - ps.row(src.skeleton.find(b[0]))).normalized();
      const Eigen::Vector3d dt =
          (pt.row(target.find(b[1])) - pt.row(target.find(b[0]))).normalized();
      EXPECT_GT(ds.dot(dt), 0.9999) << b[0] << " frame " << t;
    }
    // Standing height lands near the performer's hips.
    EXPECT_GT(pt(0, 1), 0.3);
    EXPECT_LT(pt(0, 1), 2.0);
  }
}
