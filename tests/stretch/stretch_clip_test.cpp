#include "core/stretch/stretch_clip.hpp"

#include "core/common/error.hpp"
#include "core/motion/bvh.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace toonstage;
using namespace toonstage::stretch;
using motion::Channel;

namespace {

// A two-arm figure swinging its arms: root, spine, two shoulders, elbows and hands.
motion::MotionClip swinging(int frames) {
  motion::MotionClip clip;
  auto& s = clip.skeleton;
  const std::vector<Channel> rot = {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation};
  s.add_joint("Hips", -1, {0, 0, 0},
              {Channel::kXposition, Channel::kYposition, Channel::kZposition, Channel::kZrotation,
               Channel::kXrotation, Channel::kYrotation});
  s.add_joint("Spine", 0, {0, 1, 0}, rot);
  s.add_joint("LeftArm", 1, {0.5, 0.5, 0}, rot);
  s.add_joint("LeftHand", 2, {1, 0, 0}, rot);
  s.add_joint("LeftHand_End", 3, {0.3, 0, 0}, {}, true);
  s.add_joint("RightArm", 1, {-0.5, 0.5, 0}, rot);
  s.add_joint("RightHand", 5, {-1, 0, 0}, rot);
  s.add_joint("RightHand_End", 6, {-0.3, 0, 0}, {}, true);
  clip.frame_time = 1.0 / 120.0;
  clip.channels.setZero(frames, s.channel_count());
  for (int t = 0; t < frames; ++t) {
    const double a = 60.0 * std::sin(2.0 * 3.14159 * 1.2 * t / 120.0);
    clip.channels(t, 0) = 0.01 * t;
    clip.channels(t, 9) = a;         // LeftArm Z
    clip.channels(t, 12) = 0.5 * a;  // LeftHand Z
    clip.channels(t, 15) = -a;       // RightArm Z
  }
  return clip;
}

StretchParams params() {
  StretchParams p;
  p.filter.sigma_s = 0.05;
  p.filter.amplitude = 2.0;
  return p;
}

}  // namespace

TEST(StretchClip, EffectorTargetsStretchBonesAndKeepTheRoot) {
  const auto clip = swinging(240);
  motion::MotionClip filtered;
  const StretchResult r = stretch_clip(clip, params(), &filtered);
  ASSERT_EQ(r.stretched.size(), 240u);
  EXPECT_EQ(r.stats.frames, 240);
  EXPECT_LT(r.stats.bone_ratio_min, 0.999);  // squash...
  EXPECT_GT(r.stats.bone_ratio_max, 1.001);  // ...and stretch
  EXPECT_LT(r.stats.bone_ratio_max, 2.0);
  EXPECT_NEAR(r.stats.bone_ratio_median, 1.0, 0.05);
  EXPECT_EQ(r.stats.constraint_sets, 1);
  EXPECT_EQ(r.stats.factorisations, 1);
  // The root is fixed at the pre-animated root, itself the filtered (linear) translation.
  EXPECT_LT(r.stats.root_drift_max, 1e-9);
  EXPECT_GT(r.stats.residual_max, 0.0);
  // The stretched BVH re-reads to the solved positions.
  const auto bvh = stretched_bvh(filtered, r);
  const auto back = motion::parse_bvh(motion::to_bvh_string(bvh), "s.bvh");
  for (int t = 0; t < 240; t += 17) {
    const Eigen::MatrixX3d p = motion::joint_positions(back.skeleton, back.frame(t));
    for (int j : back.skeleton.animated_joints()) {
      EXPECT_LT((p.row(j) - r.stretched[static_cast<std::size_t>(t)].row(j)).norm(), 1e-6);
    }
  }
}

TEST(StretchClip, AmplitudeZeroAndNoSourcesIsTheIdentity) {
  const auto clip = swinging(60);
  StretchParams p = params();
  p.filter.amplitude = 0.0;
  const StretchResult r = stretch_clip(clip, p);
  for (std::size_t t = 0; t < r.stretched.size(); ++t) {
    EXPECT_LT((r.stretched[t] - r.original[t]).cwiseAbs().maxCoeff(), 1e-9);
  }
  EXPECT_NEAR(r.stats.bone_ratio_min, 1.0, 1e-9);
  EXPECT_NEAR(r.stats.bone_ratio_max, 1.0, 1e-9);
}

TEST(StretchClip, EditsAndElongationCombine) {
  const auto clip = swinging(100);
  StretchParams p = params();
  p.filter.amplitude = 0.0;
  p.effectors.enabled = false;
  p.edits = parse_edits(R"(
edits:
  - {joint: LeftHand, frames: [10, 19], offset: [0, 0.5, 0], weight: 100}
  - {joint: RightHand, frames: [50, 59], target: [-3, 2, 0]}
)",
                        "edits.yaml");
  p.elongation.enabled = true;
  p.elongation.joints = {"RightArm"};
  p.elongation.gain = 0.1;
  p.elongation.clamp = 0.3;
  const StretchResult r = stretch_clip(clip, p);
  // Frames 10..19: the left hand moves up by nearly the offset (weight 100 ≫ Laplacian).
  const double up = r.stretched[15](3, 1) - r.filtered[15](3, 1);
  EXPECT_GT(up, 0.4);
  EXPECT_LT(up, 0.5 + 1e-9);
  EXPECT_NEAR(r.stretched[5](3, 1), r.filtered[5](3, 1), 0.05);
  // Sets: elongation only; + left edit; + right edit (weights differ so three sets).
  EXPECT_EQ(r.stats.constraint_sets, 3);
  EXPECT_EQ(r.stats.factorisations, 3);
  EXPECT_GT(r.stats.bone_ratio_max, 1.01);  // elongation stretched the swinging right arm
}

TEST(StretchClip, SmoothingPassKeepsEnds) {
  const auto clip = swinging(80);
  StretchParams p = params();
  const StretchResult a = stretch_clip(clip, p);
  p.smooth_iterations = 4;
  const StretchResult b = stretch_clip(clip, p);
  EXPECT_EQ(a.stretched.front(), b.stretched.front());
  EXPECT_GT((a.stretched[40] - b.stretched[40]).cwiseAbs().maxCoeff(), 0.0);
}

TEST(Edits, ErrorsNameFileLineAndKey) {
  auto line = [](const std::string& y, std::string* key) -> std::size_t {
    try {
      parse_edits(y, "e.yaml");
    } catch (const ConfigError& e) {
      *key = e.key();
      return e.line();
    }
    return 0;
  };
  std::string key;
  EXPECT_EQ(line("edits:\n  - {joint: A, frames: [5, 2], offset: [0, 0, 0]}\n", &key), 2u);
  EXPECT_EQ(key, "edits[0].frames");
  EXPECT_EQ(line("edits:\n  - {joint: A}\n", &key), 2u);
  EXPECT_EQ(line("edits:\n  - {joint: A, target: [0, x, 0]}\n", &key), 2u);
  EXPECT_EQ(key, "edits[0].target");
  EXPECT_EQ(line("edits:\n  - {joint: A, target: [0, 0, 0], wieght: 2}\n", &key), 2u);
  EXPECT_EQ(key, "edits[0].wieght");
  EXPECT_EQ(line("edit: []\n", &key), 1u);
  // An unknown joint is reported at the edit's line when the clip is stretched.
  StretchParams p = params();
  p.edits = parse_edits("edits:\n\n  - {joint: Nope, offset: [0, 0, 0]}\n", "e.yaml");
  try {
    stretch_clip(swinging(10), p);
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.line(), 3u);
  }
}

TEST(StretchMarkers, VirtualMarkerFileSolvesAndStretches) {
  // Virtual markers of a hand-posed figure with the CMU hierarchy, in millimetres.
  const motion::MarkerSet set = motion::cmu31_marker_set();
  const motion::Skeleton sk = motion::skeleton_from_hierarchy(set);
  const motion::MarkerBinding b = motion::bind_marker_set(set, sk, 0.001);
  motion::C3dFile c;
  c.rate = 100.0;
  c.units = "mm";
  c.labels = set.labels();
  const int frames = 120;
  const auto nm = static_cast<int>(c.labels.size());
  c.points.resize(frames, 3 * nm);
  c.valid.setOnes(frames, nm);
  c.residuals.setZero(frames, nm);
  std::vector<Eigen::MatrixX3d> truth;
  for (int t = 0; t < frames; ++t) {
    Eigen::MatrixX3d p(sk.size(), 3);
    for (int j = 0; j < sk.size(); ++j) {
      const int par = sk.joint(j).parent;
      // Joints the set solves from their parent's markers sit on the parent, as in CMU files.
      const std::string& name = sk.joint(j).name;
      const bool shared = name.find("HipJoint") != std::string::npos || name == "LowerBack" ||
                          name == "Neck" || name.find("Shoulder") != std::string::npos ||
                          name.find("FingerBase") != std::string::npos ||
                          name.find("Thumb") != std::string::npos;
      const Eigen::RowVector3d dir =
          shared ? Eigen::RowVector3d::Zero()
                 : Eigen::RowVector3d(std::sin(j * 1.3), std::cos(j * 0.7), 0.3 * std::sin(j));
      p.row(j) = par < 0 ? Eigen::RowVector3d(10.0 * t, 900, 0)
                         : Eigen::RowVector3d(p.row(par) + 100.0 * dir);
      // Swing one hand so the filter has something to exaggerate.
      if (name == "LeftHand") p.row(j) += Eigen::RowVector3d(0, 80.0 * std::sin(t * 0.2), 0);
    }
    truth.push_back(p);
    const Eigen::MatrixX3d m = motion::virtual_markers(b, motion::hierarchy_frame(sk, p));
    for (int k = 0; k < nm; ++k) c.points.block<1, 3>(t, 3 * k) = m.row(k);
  }
  c.valid(50, 0) = 0;  // one occluded pelvis marker
  StretchParams p = params();
  const MarkerStretch m = stretch_markers(c, set, p);
  EXPECT_EQ(m.matched_labels, nm);
  EXPECT_EQ(m.held_joint_frames, 0);
  ASSERT_EQ(m.result.original.size(), static_cast<std::size_t>(frames));
  // Markers solve back to the joints.
  double worst = 0.0;
  for (int t = 0; t < frames; ++t) {
    worst = std::max(
        worst, (m.result.original[static_cast<std::size_t>(t)] - truth[static_cast<std::size_t>(t)])
                   .cwiseAbs()
                   .maxCoeff());
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_GT(m.result.stats.bone_ratio_max, 1.001);
  // And the positions BVH reads back to the stretched positions.
  const auto bvh = positions_bvh(m.skeleton, m.result.stretched, m.rate);
  const auto back = motion::parse_bvh(motion::to_bvh_string(bvh), "p.bvh");
  EXPECT_LT((motion::joint_positions(back.skeleton, back.frame(60)) - m.result.stretched[60])
                .cwiseAbs()
                .maxCoeff(),
            1e-9);
  motion::C3dFile none = c;
  for (auto& l : none.labels) l = "X" + l;
  EXPECT_THROW(stretch_markers(none, set, p), Error);
}
