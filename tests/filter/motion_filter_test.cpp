#include "core/filter/motion_filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace toonstage;
using namespace toonstage::filter;
using motion::Channel;

namespace {

motion::Skeleton arm() {
  motion::Skeleton s;
  s.add_joint("root", -1, {0, 0, 0},
              {Channel::kXposition, Channel::kYposition, Channel::kZposition, Channel::kZrotation,
               Channel::kXrotation, Channel::kYrotation});
  s.add_joint("elbow", 0, {1, 0, 0},
              {Channel::kXrotation, Channel::kYrotation, Channel::kZrotation});
  s.add_joint("wrist", 1, {1, 0, 0}, {Channel::kYrotation});
  s.add_joint("hand", 2, {0.5, 0, 0}, {}, true);
  return s;
}

double wrap180(double a) {
  return a - 360.0 * std::round(a / 360.0);
}

double max_position_difference(const motion::MotionClip& a, const motion::MotionClip& b) {
  double worst = 0.0;
  for (int t = 0; t < a.frame_count(); ++t) {
    const Eigen::MatrixX3d pa = motion::joint_positions(a.skeleton, a.frame(t));
    const Eigen::MatrixX3d pb = motion::joint_positions(b.skeleton, b.frame(t));
    worst = std::max(worst, (pa - pb).cwiseAbs().maxCoeff());
  }
  return worst;
}

CartoonFilterParams params(double amp) {
  CartoonFilterParams p;
  p.sigma_s = 0.05;
  p.amplitude = amp;
  return p;
}

}  // namespace

TEST(EulerNearest, EveryOrderReconstructsAndPicksTheNearestSolution) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-179.0, 179.0);
  const int orders[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& o : orders) {
    for (int i = 0; i < 50; ++i) {
      const Eigen::Vector3d e(u(rng), u(rng) / 2.0, u(rng));
      const Eigen::Matrix3d R = motion::axis_rotation(o[0], e[0]) *
                                motion::axis_rotation(o[1], e[1]) *
                                motion::axis_rotation(o[2], e[2]);
      // Reference one full turn away on the first angle: the answer follows it.
      const Eigen::Vector3d ref = e + Eigen::Vector3d(360.0, 0.0, -360.0);
      const Eigen::Vector3d got = euler_nearest(R, o, ref);
      EXPECT_LT((got - ref).cwiseAbs().maxCoeff(), 1e-6);
    }
    // Gimbal lock (middle angle ±90°): the first and last angles are no longer separable; any
    // answer must still give the same rotation.
    for (double beta : {90.0, -90.0, 89.99999, -89.99999}) {
      const Eigen::Vector3d e(u(rng), beta, u(rng));
      const Eigen::Matrix3d R = motion::axis_rotation(o[0], e[0]) *
                                motion::axis_rotation(o[1], e[1]) *
                                motion::axis_rotation(o[2], e[2]);
      const Eigen::Vector3d got = euler_nearest(R, o, e);
      const Eigen::Matrix3d back = motion::axis_rotation(o[0], got[0]) *
                                   motion::axis_rotation(o[1], got[1]) *
                                   motion::axis_rotation(o[2], got[2]);
      EXPECT_LT((back - R).cwiseAbs().maxCoeff(), 1e-9) << "beta " << beta;
    }
  }
}

TEST(MotionFilter, ZeroAmplitudeReproducesTheClip) {
  motion::MotionClip clip;
  clip.skeleton = arm();
  clip.channels.resize(60, clip.skeleton.channel_count());
  std::mt19937 rng(2);
  std::normal_distribution<double> n(0.0, 20.0);
  for (int t = 0; t < 60; ++t) {
    for (int c = 0; c < clip.skeleton.channel_count(); ++c) clip.channels(t, c) = wrap180(n(rng));
  }
  const auto out = filter_motion(clip, params(0.0));
  EXPECT_LT((out.channels - clip.channels).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(MotionFilter, RotationPastTheEulerWrapHasNoArtefact) {
  // The elbow turns steadily about Z at 3°/frame through ±180: a ramp in angle, which the
  // cartoon filter leaves unchanged; filtering the raw (wrapped) Euler values would throw the
  // arm around at every wrap.
  motion::MotionClip clip;
  clip.skeleton = arm();
  clip.channels.setZero(120, clip.skeleton.channel_count());
  for (int t = 0; t < 120; ++t) {
    clip.channels(t, 6 + 2) = wrap180(150.0 + 3.0 * t);
    clip.channels(t, 3) = 25.0;      // the root turned about Z too
    clip.channels(t, 0) = 0.01 * t;  // root translation ramp
  }
  const auto out = filter_motion(clip, params(2.0));
  EXPECT_LT(max_position_difference(out, clip), 1e-9);
}

TEST(MotionFilter, GimbalFlippedFramesFilterLikeTheirEquivalent) {
  motion::MotionClip clip;
  clip.skeleton = arm();
  clip.channels.setZero(80, clip.skeleton.channel_count());
  for (int t = 0; t < 80; ++t) {
    const double s = std::sin(t * 0.15);
    clip.channels(t, 3) = 30.0 * s;
    clip.channels(t, 4) = 40.0 * s;
    clip.channels(t, 5) = 10.0 + 5.0 * s;
    clip.channels(t, 6) = 60.0 * s;
    clip.channels(t, 7) = 20.0;
    clip.channels(t, 8) = -30.0 * s;
  }
  motion::MotionClip flipped = clip;
  for (int t = 30; t < 50; ++t) {
    // (a, b, c) and (a+180, 180-b, c+180) are the same rotation.
    flipped.channels(t, 6) = wrap180(clip.channels(t, 6) + 180.0);
    flipped.channels(t, 7) = 180.0 - clip.channels(t, 7);
    flipped.channels(t, 8) = wrap180(clip.channels(t, 8) + 180.0);
  }
  const auto a = filter_motion(clip, params(1.5));
  const auto b = filter_motion(flipped, params(1.5));
  EXPECT_LT(max_position_difference(a, b), 1e-9);
  EXPECT_GT(max_position_difference(a, clip), 1e-3);  // and the filter did something
}

TEST(MotionFilter, StreamingFormEmitsTheBatchFrames) {
  motion::MotionClip clip;
  clip.skeleton = arm();
  clip.channels.setZero(50, clip.skeleton.channel_count());
  for (int t = 0; t < 50; ++t) clip.channels(t, 3) = std::cos(t * 0.2) * 40.0;
  auto p = params(1.0);
  p.mode = FilterMode::kLive;
  const auto batch = filter_motion(clip, p);
  StreamingMotionFilter f(clip.skeleton, clip.rate(), p);
  EXPECT_EQ(f.lookahead_frames(), 2);
  std::vector<double> out(static_cast<std::size_t>(clip.skeleton.channel_count()));
  int emitted = 0;
  for (int t = 0; t < 50; ++t) {
    if (f.push(clip.frame(t), out)) {
      EXPECT_EQ(f.output_frame(), t - 2);
      for (int c = 0; c < clip.skeleton.channel_count(); ++c) {
        EXPECT_NEAR(out[static_cast<std::size_t>(c)], batch.channels(f.output_frame(), c), 1e-12);
      }
      ++emitted;
    }
  }
  while (f.drain(out)) ++emitted;
  EXPECT_EQ(emitted, 50);
}
