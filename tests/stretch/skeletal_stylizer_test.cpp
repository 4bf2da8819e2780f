#include "core/stretch/skeletal_stylizer.hpp"

#include "core/stretch/stretch_clip.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace toonstage;
using namespace toonstage::stretch;
using motion::Channel;

namespace {

// Root, spine, an arm of three bones; the arm swings fast for a while, then holds still.
motion::MotionClip arm_clip(int frames) {
  motion::MotionClip clip;
  auto& s = clip.skeleton;
  const std::vector<Channel> rot = {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
  s.add_joint("Hips", -1, {0, 0, 0},
              {Channel::kXposition, Channel::kYposition, Channel::kZposition, Channel::kZrotation,
               Channel::kYrotation, Channel::kXrotation});
  s.add_joint("Spine", 0, {0, 1, 0}, rot);
  s.add_joint("Arm", 1, {0.3, 0.2, 0}, rot);
  s.add_joint("ForeArm", 2, {0.5, 0, 0}, rot);
  s.add_joint("Hand", 3, {0.4, 0, 0}, rot);
  s.add_joint("Hand_End", 4, {0.1, 0, 0}, {}, true);
  clip.frame_time = 1.0 / 120.0;
  clip.channels.setZero(frames, s.channel_count());
  for (int t = 0; t < frames; ++t) {
    const double phase = std::min(t, 120) / 120.0;
    clip.channels(t, 0) = 0.002 * t;
    clip.channels(t, 9) = 80.0 * std::sin(2.0 * M_PI * 1.5 * phase);         // Arm Z
    clip.channels(t, 12) = 50.0 * std::sin(2.0 * M_PI * 1.5 * phase + 1.0);  // ForeArm Z
  }
  return clip;
}

StretchParams defaults() {
  return StretchParams{};
}

}  // namespace

TEST(SkeletalStylizer, StreamingEqualsTheBatchDriverFrameByFrame) {
  const auto clip = arm_clip(200);
  const StretchResult batch = stretch_clip(clip, defaults());
  SkeletalStylizer s(clip.skeleton, clip.rate(), defaults());
  EXPECT_EQ(s.lookahead_frames(), 18);  // ceil(3 · 0.05 s · 120 Hz)
  StylizedFrame f;
  std::int64_t next = 0;
  for (int t = 0; t < clip.frame_count(); ++t) {
    if (s.push(clip.frame(t), 1000 + t, f)) {
      EXPECT_EQ(f.frame, 1000 + next);
      EXPECT_EQ(t - next, s.lookahead_frames());  // frame t−L comes out when t is in
      EXPECT_EQ(f.stretched, batch.stretched[static_cast<std::size_t>(next)]);
      ++next;
    }
  }
  while (s.drain(f)) {
    EXPECT_EQ(f.stretched, batch.stretched[static_cast<std::size_t>(next)]);
    ++next;
  }
  EXPECT_EQ(next, 200);
}

TEST(SkeletalStylizer, RotationsAreFilteredAndBonesSquashAndStretch) {
  const auto clip = arm_clip(240);
  const StretchResult r = stretch_clip(clip, defaults());
  // The rotation filter alone keeps bone lengths: p̃ has the original bones.
  for (std::size_t t = 0; t < r.filtered.size(); t += 13) {
    EXPECT_NEAR((r.filtered[t].row(3) - r.filtered[t].row(2)).norm(), 0.5, 1e-9);
    EXPECT_NEAR((r.filtered[t].row(4) - r.filtered[t].row(3)).norm(), 0.4, 1e-9);
  }
  // The solve stretches and squashes them, and the root stays where the filter put it.
  EXPECT_GT(r.stats.bone_ratio_max, 1.1);
  EXPECT_LT(r.stats.bone_ratio_min, 0.99);
  EXPECT_LT(r.stats.root_drift_max, 1e-9 + 0.002 * 240);
  for (std::size_t t = 0; t < r.filtered.size(); ++t)
    EXPECT_EQ(r.stretched[t].row(0), r.filtered[t].row(0));
  // Once the arm holds still (and the filter window has passed), nothing is stretched.
  const auto& still = r.stretched[230];
  EXPECT_NEAR((still.row(4) - still.row(3)).norm(), 0.4, 1e-6);
}

TEST(SkeletalStylizer, ElongationFollowsTheSpeed) {
  auto clip = arm_clip(240);
  StretchParams p = defaults();
  p.filter.amplitude = 0.0;  // no filter: only the motion-driven elongation acts
  p.effectors.weight = 0.0;
  const StretchResult r = stretch_clip(clip, p);
  // Fast swing: the hand's bone is longer; standing still: exact.
  double longest = 0.0;
  for (int t = 10; t < 110; ++t)
    longest = std::max(longest, (r.stretched[static_cast<std::size_t>(t)].row(4) -
                                 r.stretched[static_cast<std::size_t>(t)].row(3))
                                    .norm());
  EXPECT_GT(longest, 0.4 * 1.05);
  EXPECT_NEAR((r.stretched[200].row(4) - r.stretched[200].row(3)).norm(), 0.4, 1e-9);
  EXPECT_LT((r.stretched[200] - r.original[200]).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(SkeletalStylizer, NothingToDoIsTheIdentity) {
  const auto clip = arm_clip(60);
  StretchParams p = defaults();
  p.filter.amplitude = 0.0;
  p.effectors.enabled = false;
  p.elongation.enabled = false;
  const StretchResult r = stretch_clip(clip, p);
  for (std::size_t t = 0; t < r.stretched.size(); ++t)
    EXPECT_LT((r.stretched[t] - r.original[t]).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(SkeletalStylizer, StreamedSmoothingIsTheBatchPass) {
  const auto clip = arm_clip(90);
  StretchParams p = defaults();
  std::vector<Eigen::MatrixX3d> want = stretch_clip(clip, p).stretched;
  temporal_smooth(want, 3);
  p.smooth_iterations = 3;
  SkeletalStylizer s(clip.skeleton, clip.rate(), p);
  EXPECT_EQ(s.lookahead_frames(), 18 + 3);
  std::vector<Eigen::MatrixX3d> got;
  StylizedFrame f;
  for (int t = 0; t < clip.frame_count(); ++t)
    if (s.push(clip.frame(t), t, f)) got.push_back(f.stretched);
  while (s.drain(f)) got.push_back(f.stretched);
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t t = 0; t < got.size(); ++t)
    EXPECT_LT((got[t] - want[t]).cwiseAbs().maxCoeff(), 1e-12) << t;
}

TEST(SkeletalStylizer, EditsApplyBySourceFrameAndParametersChangeAtAFrameBoundary) {
  const auto clip = arm_clip(120);
  StretchParams p = defaults();
  p.edits = parse_edits(
      "edits:\n  - {joint: Hand, frames: [1040, 1049], offset: [0, 0.3, 0], weight: 100}\n",
      "e.yaml");
  SkeletalStylizer s(clip.skeleton, clip.rate(), p);
  StylizedFrame f;
  std::vector<StylizedFrame> out;
  for (int t = 0; t < clip.frame_count(); ++t) {
    if (t == 80) {
      StretchParams q = s.params();
      q.filter.sigma_s = 0.02;  // L 18 -> 8: the frames that would now be late are skipped
      s.set_params(q);
    }
    if (s.push(clip.frame(t), 1000 + t, f)) out.push_back(f);
  }
  for (const auto& o : out) {
    const double up = o.stretched(4, 1) - o.filtered(4, 1);
    if (o.frame >= 1040 && o.frame <= 1049) {
      EXPECT_GT(up, 0.25) << o.frame;
    }
  }
  EXPECT_EQ(s.lookahead_frames(), 8);
  EXPECT_EQ(s.skipped_frames(), 10);
  for (std::size_t k = 1; k < out.size(); ++k) EXPECT_GT(out[k].frame, out[k - 1].frame);
  // A bad value is refused and the old ones stay.
  StretchParams bad = s.params();
  bad.filter.sigma_s = -1.0;
  EXPECT_THROW(s.set_params(bad), std::invalid_argument);
  EXPECT_EQ(s.params().filter.sigma_s, 0.02);
}
