#include "core/motion/bvh.hpp"

#include "tests/support/test_data.hpp"

#include <gtest/gtest.h>

#include <random>

using namespace toonstage;
using namespace toonstage::motion;

namespace {

double max_bone_length_drift(const MotionClip& clip) {
  const auto bones = clip.skeleton.bones();
  std::vector<double> rest(bones.size());
  double worst = 0.0;
  for (int t = 0; t < clip.frame_count(); ++t) {
    const Eigen::MatrixX3d p = joint_positions(clip.skeleton, clip.frame(t));
    for (std::size_t b = 0; b < bones.size(); ++b) {
      const double len = (p.row(bones[b].first) - p.row(bones[b].second)).norm();
      if (t == 0) {
        rest[b] = len;
      } else if (rest[b] > 1e-9) {
        worst = std::max(worst, std::abs(len - rest[b]) / rest[b]);
      }
    }
  }
  return worst;
}

}  // namespace

TEST(BvhWriter, StretchedSkeletonReadsBackToTheSamePositions) {
  auto f = test::shared_data_file("bvh/cmu_02_04_jump.bvh");
  if (!f) GTEST_SKIP() << test::skip_reason();
  MotionClip clip = read_bvh(*f);
  clip.channels.conservativeResize(20, Eigen::NoChange);
  const Skeleton stretch = stretchable_skeleton(clip.skeleton);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.7, 1.6);
  MotionClip out;
  out.skeleton = stretch;
  out.frame_time = clip.frame_time;
  out.channels.resize(clip.frame_count(), stretch.channel_count());
  std::vector<Eigen::MatrixX3d> targets;
  for (int t = 0; t < clip.frame_count(); ++t) {
    // Scale every bone by its own factor, as a stretch solve would.
    const Eigen::MatrixX3d p = joint_positions(clip.skeleton, clip.frame(t));
    Eigen::MatrixX3d q = p;
    for (int j = 1; j < clip.skeleton.size(); ++j) {
      const int par = clip.skeleton.joint(j).parent;
      const double s = clip.skeleton.joint(j).is_end_site ? 1.0 : u(rng);
      q.row(j) = q.row(par) + s * (p.row(j) - p.row(par));
    }
    std::vector<double> frame(static_cast<std::size_t>(stretch.channel_count()));
    stretched_frame(clip.skeleton, clip.frame(t), stretch, q, frame);
    for (std::size_t c = 0; c < frame.size(); ++c) out.channels(t, static_cast<int>(c)) = frame[c];
    targets.push_back(q);
  }
  BvhWriteOptions o;
  o.decimals = 6;  // as a recorder would write; still well inside 1e-4
  const MotionClip back = parse_bvh(to_bvh_string(out, o), "stretched.bvh");
  double worst = 0.0;
  for (int t = 0; t < back.frame_count(); ++t) {
    const Eigen::MatrixX3d p = joint_positions(back.skeleton, back.frame(t));
    for (int j : back.skeleton.animated_joints()) {
      worst = std::max(worst, (p.row(j) - targets[static_cast<std::size_t>(t)].row(j)).norm());
    }
  }
  EXPECT_LT(worst, 1e-4);
  // OFFSET is 0 on every animated joint, so "position replaces OFFSET" readers agree.
  for (int j : back.skeleton.animated_joints())
    EXPECT_EQ(back.skeleton.joint(j).offset.norm(), 0.0);
}

TEST(BvhData, EveryClipParsesAndKeepsBoneLengths) {
  struct Expect {
    const char* file;
    int joints;  // incl. end sites
    int channels;
    int frames;
  };
  const Expect files[] = {{"bvh/cmu_12_01_walk.bvh", 38, 96, 524},
                          {"bvh/cmu_02_04_jump.bvh", 38, 96, 484},
                          {"bvh/bvh_test1.bvh", 29, 75, 75},
                          {"bvh/bvh_test3.bvh", 73, 183, 100},
                          {"bvh/standard_skeleton.bvh", 29, 75, 1}};
  for (const auto& e : files) {
    auto f = test::shared_data_file(e.file);
    if (!f) GTEST_SKIP() << test::skip_reason();
    const MotionClip clip = read_bvh(*f);
    EXPECT_EQ(clip.skeleton.size(), e.joints) << e.file;
    EXPECT_EQ(clip.skeleton.channel_count(), e.channels) << e.file;
    EXPECT_EQ(clip.frame_count(), e.frames) << e.file;
    EXPECT_EQ(clip.skeleton.joint(0).name, "Hips") << e.file;
    EXPECT_LT(max_bone_length_drift(clip), 1e-6) << e.file;
  }
  auto f = test::shared_data_file("bvh/cmu_12_01_walk.bvh");
  const MotionClip walk = read_bvh(*f);
  EXPECT_EQ(walk.frame_time, 0.0083333);
  EXPECT_EQ(walk.skeleton.joint(0).channels.size(), 6u);
}
