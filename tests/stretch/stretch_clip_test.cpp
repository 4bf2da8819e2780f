#include "core/stretch/stretch_clip.hpp"

#include "core/common/error.hpp"
#include "core/motion/bvh.hpp"
#include "core/motion/marker_pose.hpp"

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
  p.elongation.enabled = false;  // the motion-driven source stretches even an unfiltered motion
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

// A C3D made of the virtual markers of a rotation motion on the CMU set's own rest skeleton (in
// millimetres): the frame-by-frame solve recovers the joints, and the file stretches.
TEST(StretchMarkers, VirtualMarkerFileSolvesAndStretches) {
  const motion::MarkerSet set = motion::cmu31_marker_set();
  const motion::Skeleton hierarchy = motion::skeleton_from_hierarchy(set);
  const motion::MarkerBinding hb = motion::bind_marker_set(set, hierarchy, 0.001);
  const motion::MarkerPoseSolver poser(set, hb);
  const motion::Skeleton& rest = poser.skeleton();  // rest offsets in mm
  const motion::MarkerBinding b = motion::bind_marker_set(set, rest, 0.001);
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
  std::vector<double> frame(static_cast<std::size_t>(rest.channel_count()), 0.0);
  const int left_arm = rest.find("LeftArm"), left_fore = rest.find("LeftForeArm");
  for (int t = 0; t < frames; ++t) {
    std::fill(frame.begin(), frame.end(), 0.0);
    frame[0] = 10.0 * t;
    frame[1] = 900.0;
    frame[3] = 20.0 * std::sin(t * 0.05);  // root Z
    frame[static_cast<std::size_t>(rest.joint(left_arm).first_channel)] = 70.0 * std::sin(t * 0.2);
    frame[static_cast<std::size_t>(rest.joint(left_fore).first_channel + 1)] =
        40.0 * std::sin(t * 0.15);
    truth.push_back(motion::joint_positions(rest, frame));
    const Eigen::MatrixX3d m = motion::virtual_markers(b, frame);
    for (int k = 0; k < nm; ++k) c.points.block<1, 3>(t, 3 * k) = m.row(k);
  }
  StretchParams p = params();
  const MarkerStretch m = stretch_markers(c, set, p);
  EXPECT_EQ(m.matched_labels, nm);
  EXPECT_EQ(m.held_joint_frames, 0);
  ASSERT_EQ(m.result.original.size(), static_cast<std::size_t>(frames));
  double worst = 0.0;
  for (int t = 0; t < frames; ++t) {
    worst = std::max(
        worst, (m.result.original[static_cast<std::size_t>(t)] - truth[static_cast<std::size_t>(t)])
                   .cwiseAbs()
                   .maxCoeff());
  }
  EXPECT_LT(worst, 1e-6);  // mm
  EXPECT_GT(m.result.stats.bone_ratio_max, 1.001);
  // The stretched BVH reads back to the stretched positions.
  const auto bvh = stretched_bvh(m.filtered, m.result);
  const auto back = motion::parse_bvh(motion::to_bvh_string(bvh), "p.bvh");
  EXPECT_LT((motion::joint_positions(back.skeleton, back.frame(60)).topRows(rest.size()) -
             m.result.stretched[60])
                .cwiseAbs()
                .maxCoeff(),
            1e-6);
  // A file whose labels the set mostly misses is refused, naming what is missing.
  motion::C3dFile few = c;
  for (std::size_t k = 6; k < few.labels.size(); ++k) few.labels[k] = "X" + few.labels[k];
  try {
    stretch_markers(few, set, p);
    ADD_FAILURE() << "a file with 6 of the set's labels was stretched";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing: "), std::string::npos) << e.what();
  }
}

namespace {

TEST(EditsFile, FormatReadsBackAsTheSameEdits) {
  std::vector<toonstage::stretch::JointEdit> in(3);
  in[0].joint = "LeftHand";
  in[0].value = {0.1, 1.0 / 3.0, -2.5e-7};
  in[1].joint = "mixamorig:Head";  // a name that needs quoting
  in[1].first_frame = 12;
  in[1].last_frame = 40;
  in[1].absolute = true;
  in[1].value = {1, 2, 3};
  in[1].weight = 4.5;
  in[2].joint = "RightFoot";
  in[2].first_frame = 7;  // to the end
  const auto out = toonstage::stretch::parse_edits(toonstage::stretch::format_edits(in), "t");
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    EXPECT_EQ(out[i].joint, in[i].joint);
    EXPECT_EQ(out[i].first_frame, in[i].first_frame);
    EXPECT_EQ(out[i].last_frame < 0 ? 1'000'000'000 : out[i].last_frame,
              in[i].last_frame < 0 ? 1'000'000'000 : in[i].last_frame);
    EXPECT_EQ(out[i].absolute, in[i].absolute);
    EXPECT_EQ(out[i].value, in[i].value);  // exactly: 17 significant digits
    EXPECT_EQ(out[i].weight, in[i].weight);
  }
  EXPECT_TRUE(toonstage::stretch::parse_edits(toonstage::stretch::format_edits({}), "t").empty());
}

}  // namespace
