#include "core/motion/marker_pose.hpp"

#include "core/common/error.hpp"
#include "core/motion/marker_set.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace toonstage;
using namespace toonstage::motion;

namespace {

// Virtual markers of a moving pose on the CMU set's rest skeleton, solved back frame by frame.
struct Stage {
  MarkerSet set = cmu31_marker_set();
  Skeleton hierarchy = skeleton_from_hierarchy(set);
  MarkerBinding solve_binding = bind_marker_set(set, hierarchy, 1.0);
  MarkerPoseSolver poser{set, solve_binding};
  Skeleton truth_skeleton = poser.skeleton();  // the set's rest offsets, metres
  MarkerBinding truth_binding = bind_marker_set(set, truth_skeleton, 1.0);
  MarkerSolver solver{solve_binding};
  JointSolution sol;
  std::vector<double> pose =
      std::vector<double>(static_cast<std::size_t>(truth_skeleton.channel_count()), 0.0);

  std::vector<double> truth_frame(int t) const {
    std::vector<double> f(static_cast<std::size_t>(truth_skeleton.channel_count()), 0.0);
    f[0] = 0.01 * t;
    f[1] = 0.95;
    f[3] = 30.0 * std::sin(t * 0.03);
    f[4] = 10.0 * t;  // the performer turns about the vertical
    auto set_angle = [&](const char* joint, int axis, double deg) {
      const int j = truth_skeleton.find(joint);
      f[static_cast<std::size_t>(truth_skeleton.joint(j).first_channel + axis)] = deg;
    };
    set_angle("LeftArm", 0, 60.0 * std::sin(t * 0.2));
    set_angle("LeftForeArm", 1, 45.0 * std::sin(t * 0.13));
    set_angle("RightUpLeg", 2, 35.0 * std::sin(t * 0.1));
    set_angle("RightLeg", 2, 30.0 + 30.0 * std::sin(t * 0.1));
    set_angle("Spine", 0, 10.0 * std::sin(t * 0.07));
    return f;
  }

  // Solves frame t with `hidden` markers occluded; returns the FK of the solved pose.
  Eigen::MatrixX3d solve(int t, const std::vector<std::string>& hidden = {}) {
    const Eigen::MatrixX3d m = virtual_markers(truth_binding, truth_frame(t));
    std::vector<std::uint8_t> valid(static_cast<std::size_t>(m.rows()), 1);
    for (const auto& h : hidden) valid[static_cast<std::size_t>(set.marker_index(h))] = 0;
    solver.solve(m, valid, sol);
    poser.solve(m, valid, sol, pose);
    return joint_positions(poser.skeleton(), pose);
  }
};

}  // namespace

TEST(MarkerPose, SolvesEveryJointOfARotationMotion) {
  Stage s;
  double worst = 0.0;
  for (int t = 0; t < 200; ++t) {
    const Eigen::MatrixX3d got = s.solve(t);
    const Eigen::MatrixX3d want = joint_positions(s.truth_skeleton, s.truth_frame(t));
    worst = std::max(worst, (got - want).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-9);
  EXPECT_TRUE(s.poser.calibrated());
  // Segments with their own markers and a child get their full rotation back (twist too).
  const auto truth = s.truth_frame(199);
  for (const char* name : {"Hips", "LeftForeArm", "RightLeg", "Spine1"}) {
    const int j = s.truth_skeleton.find(name);
    std::vector<Eigen::Affine3d> a, b;
    forward_kinematics(s.truth_skeleton, truth, a);
    forward_kinematics(s.poser.skeleton(), s.pose, b);
    const Eigen::Matrix3d d = a[static_cast<std::size_t>(j)].linear().transpose() *
                              b[static_cast<std::size_t>(j)].linear();
    EXPECT_LT(Eigen::AngleAxisd(d).angle(), 1e-6) << name;
  }
}

TEST(MarkerPose, AnOccludedLimbKeepsItsLengthAndRotation) {
  Stage s;
  for (int t = 0; t < 150; ++t) s.solve(t);
  const int fore = s.poser.skeleton().find("LeftForeArm");
  const int hand = s.poser.skeleton().find("LeftHand");
  const double forearm = s.poser.skeleton().joint(hand).offset.norm();
  const std::vector<double> before = s.pose;
  // Every marker of the forearm and hand gone for 40 frames (longer than the solver's hold).
  std::vector<std::string> hidden;
  for (const auto& m : s.set.markers)
    if (m.joint == "LeftForeArm" || m.joint == "LeftHand" || m.joint == "LeftFingerBase" ||
        m.joint == "LeftHandIndex1" || m.joint == "LThumb")
      hidden.push_back(m.label);
  ASSERT_FALSE(hidden.empty());
  for (int t = 150; t < 190; ++t) {
    const Eigen::MatrixX3d p = s.solve(t, hidden);
    ASSERT_TRUE(p.allFinite());
    EXPECT_NEAR((p.row(hand) - p.row(fore)).norm(), forearm, 1e-9);
    // The hidden segment holds its rotation relative to its parent: no flung limb.
    const auto c = static_cast<std::size_t>(s.poser.skeleton().joint(hand).first_channel);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(s.pose[c + a], before[c + a], 1e-6);  // degrees
  }
  // Back in view, it is found again.
  s.solve(190);
  const Eigen::MatrixX3d p = s.solve(191);
  EXPECT_LT((p - joint_positions(s.truth_skeleton, s.truth_frame(191))).cwiseAbs().maxCoeff(),
            1e-9);
}

TEST(MarkerPose, ASetWithoutRestOffsetsCalibratesFromTheTake) {
  Stage s;
  MarkerSet bare = s.set;
  bare.rest_offsets.clear();
  MarkerPoseSolver poser(bare, s.solve_binding, MarkerPoseOptions{30});
  EXPECT_EQ(poser.skeleton().joint(poser.skeleton().find("LeftLeg")).offset.norm(), 0.0);
  std::vector<double> pose(static_cast<std::size_t>(poser.skeleton().channel_count()), 0.0);
  double worst = 0.0;
  for (int t = 0; t < 100; ++t) {
    const Eigen::MatrixX3d m = virtual_markers(s.truth_binding, s.truth_frame(t));
    const std::vector<std::uint8_t> valid(static_cast<std::size_t>(m.rows()), 1);
    s.solver.solve(m, valid, s.sol);
    poser.solve(m, valid, s.sol, pose);
    const Eigen::MatrixX3d got = joint_positions(poser.skeleton(), pose);
    worst = std::max(
        worst, (got - joint_positions(s.truth_skeleton, s.truth_frame(t))).cwiseAbs().maxCoeff());
  }
  EXPECT_TRUE(poser.calibrated());
  EXPECT_LT(worst, 1e-9);  // rest = the first frame, lengths exact: the same positions
  const int leg = poser.skeleton().find("LeftLeg");
  EXPECT_NEAR(poser.skeleton().joint(leg).offset.norm(), s.truth_skeleton.joint(leg).offset.norm(),
              1e-12);
}

TEST(MarkerPose, HierarchyOffsetsAreAllOrNone) {
  const std::string base = R"(name: t
units: m
markers:
  - {label: A, joint: R, offset: [0.1, 0, 0]}
joints:
  - {joint: R, markers: [A]}
hierarchy:
  - {joint: R, parent: ~, offset: [0, 0, 0]}
)";
  EXPECT_NO_THROW(parse_marker_set(base + "  - {joint: C, parent: R, offset: [0, 1, 0]}\n", "t"));
  try {
    parse_marker_set(base + "  - {joint: C, parent: R}\n", "t.yaml");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "hierarchy[1].offset");
    EXPECT_EQ(e.line(), 9u);
  }
}
