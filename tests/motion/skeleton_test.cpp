#include "core/motion/skeleton.hpp"

#include <gtest/gtest.h>

using namespace toonstage::motion;

namespace {

Skeleton two_bone_arm() {
  Skeleton s;
  s.add_joint("root", -1, {0, 0, 0},
              {Channel::kXposition, Channel::kYposition, Channel::kZposition, Channel::kZrotation,
               Channel::kXrotation, Channel::kYrotation});
  s.add_joint("elbow", 0, {1, 0, 0},
              {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation});
  s.add_joint("hand", 1, {1, 0, 0}, {}, true);
  return s;
}

}  // namespace

TEST(Skeleton, BuildsHierarchyAndChannelIndices) {
  const Skeleton s = two_bone_arm();
  ASSERT_EQ(s.size(), 3);
  EXPECT_EQ(s.channel_count(), 9);
  EXPECT_EQ(s.joint(1).first_channel, 6);
  EXPECT_EQ(s.joint(0).children, std::vector<int>({1}));
  EXPECT_EQ(s.find("hand"), 2);
  EXPECT_EQ(s.find("nope"), -1);
  EXPECT_EQ(s.bones().size(), 2u);
  EXPECT_EQ(s.animated_joints(), std::vector<int>({0, 1}));
}

TEST(Skeleton, RejectsMissingParent) {
  Skeleton s;
  s.add_joint("root", -1, {0, 0, 0});
  EXPECT_THROW(s.add_joint("x", 5, {0, 0, 0}), std::invalid_argument);
}

TEST(ForwardKinematics, RestPoseIsSumOfOffsets) {
  const auto p = rest_positions(two_bone_arm());
  EXPECT_TRUE(p.row(2).isApprox(Eigen::RowVector3d(2, 0, 0)));
}

TEST(ForwardKinematics, RotationOrderFollowsChannelOrder) {
  // Elbow ZXY: 90 deg about Z turns the forearm (+X) to +Y.
  const Skeleton s = two_bone_arm();
  std::vector<double> frame(9, 0.0);
  frame[6] = 90.0;
  const auto p = joint_positions(s, frame);
  EXPECT_NEAR(p(2, 0), 1.0, 1e-12);
  EXPECT_NEAR(p(2, 1), 1.0, 1e-12);
  // R = Rz(90)·Rx(90): X stays X under Rx, then Rz sends it to Y.
  frame[7] = 90.0;
  const auto q = joint_positions(s, frame);
  EXPECT_NEAR(q(2, 1), 1.0, 1e-12);
  EXPECT_NEAR(q(2, 2), 0.0, 1e-12);
}

TEST(ForwardKinematics, RootTranslationAddsToOffset) {
  const Skeleton s = two_bone_arm();
  std::vector<double> frame(9, 0.0);
  frame[0] = 5.0;
  frame[2] = -1.0;
  const auto p = joint_positions(s, frame);
  EXPECT_TRUE(p.row(0).isApprox(Eigen::RowVector3d(5, 0, -1)));
  EXPECT_TRUE(p.row(2).isApprox(Eigen::RowVector3d(7, 0, -1)));
}
