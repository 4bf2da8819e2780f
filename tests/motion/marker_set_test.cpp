#include "core/motion/marker_set.hpp"

#include "core/common/error.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace toonstage;
using namespace toonstage::motion;

namespace {

Skeleton arm() {
  Skeleton s;
  s.add_joint("root", -1, {0, 0, 0},
              {Channel::kXposition, Channel::kYposition, Channel::kZposition, Channel::kZrotation,
               Channel::kXrotation, Channel::kYrotation});
  s.add_joint("elbow", 0, {1, 0, 0},
              {Channel::kZrotation, Channel::kXrotation, Channel::kYrotation});
  s.add_joint("hand", 1, {1, 0, 0}, {}, true);
  return s;
}

const char* kSet = R"(
name: arm
units: cm
max_gap_frames: 3
markers:
  - {label: R1, joint: root, offset: [10, 0, 5]}
  - {label: R2, joint: root, offset: [-10, 0, 5]}
  - {label: R3, joint: root, offset: [0, 10, -5]}
  - {label: E1, joint: elbow, offset: [0, 0, 4]}
  - {label: E2, joint: elbow, offset: [0, 0, -4]}
joints:
  - {joint: root, markers: [R1, R2, R3], fit: rigid}
  - {joint: elbow, markers: [E1, E2], weights: [1, 1]}
)";

std::size_t config_error_line(const std::string& yaml, std::string* key = nullptr) {
  try {
    parse_marker_set(yaml, "set.yaml");
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), "set.yaml");
    if (key) *key = e.key();
    return e.line();
  }
  ADD_FAILURE() << "no ConfigError";
  return 0;
}

std::string with(std::string s, const std::string& from, const std::string& to) {
  const auto p = s.find(from);
  EXPECT_NE(p, std::string::npos);
  return s.replace(p, from.size(), to);
}

}  // namespace

TEST(MarkerSet, ParsesUnitsFitsAndWeights) {
  const MarkerSet set = parse_marker_set(kSet, "arm.yaml");
  EXPECT_EQ(set.name, "arm");
  EXPECT_DOUBLE_EQ(set.metres_per_unit, 0.01);
  ASSERT_EQ(set.markers.size(), 5u);
  EXPECT_EQ(set.markers[2].offset, Eigen::Vector3d(0, 10, -5));
  ASSERT_EQ(set.joints.size(), 2u);
  EXPECT_EQ(set.joints[0].fit, JointFit::kRigid);
  EXPECT_EQ(set.joints[1].fit, JointFit::kCentroid);
  EXPECT_EQ(set.marker_index("E2"), 4);
  EXPECT_EQ(match_labels(set, {"E1", "X", "R1"}), (std::vector<int>{3, -1, 0}));
  // Vicon Nexus "Subject:LABEL", fixed-width padding and case; a set marker matches once.
  EXPECT_EQ(match_labels(set, {"Daphnee:e1", "R1  ", "Daphnee:R1", "x:E2"}),
            (std::vector<int>{3, 0, -1, 4}));
}

TEST(MarkerSet, ErrorsNameFileLineAndKey) {
  std::string key;
  EXPECT_EQ(config_error_line(with(kSet, "joint: elbow, offset", "jont: elbow, offset"), &key), 9u);
  EXPECT_EQ(key, "markers[3].jont");
  EXPECT_EQ(config_error_line(with(kSet, "[0, 0, -4]", "[0, zero, -4]"), &key), 10u);
  EXPECT_EQ(key, "markers[4].offset");
  EXPECT_EQ(config_error_line(with(kSet, "label: E2", "label: E1"), &key), 10u);
  EXPECT_EQ(config_error_line(with(kSet, "[R1, R2, R3]", "[R1, R2, R9]"), &key), 12u);
  EXPECT_EQ(key, "joints[0].markers");
  EXPECT_EQ(config_error_line(with(kSet, "[R1, R2, R3], fit: rigid", "[R1, R2], fit: rigid"), &key),
            12u);
  EXPECT_EQ(config_error_line(with(kSet, "units: cm", "units: furlong"), &key), 3u);
  EXPECT_EQ(config_error_line(with(kSet, "weights: [1, 1]", "weights: [1]"), &key), 13u);
  EXPECT_GT(config_error_line("markers: [ {label: A"), 0u);  // YAML syntax error
}

TEST(MarkerSolver, VirtualMarkersSolveBackExactly) {
  const Skeleton s = arm();
  const MarkerSet set = parse_marker_set(kSet, "arm.yaml");
  // Skeleton in decimetres: offsets scale by 0.01 / 0.1.
  const MarkerBinding b = bind_marker_set(set, s, 0.1);
  EXPECT_NEAR(b.offsets[0].x(), 1.0, 1e-12);
  std::vector<double> frame = {0.5, 1.0, -2.0, 30.0, 10.0, -20.0, 45.0, 5.0, 0.0};
  const Eigen::MatrixX3d m = virtual_markers(b, frame);
  MarkerSolver solver(b);
  JointSolution sol;
  const std::vector<std::uint8_t> valid(5, 1);
  solver.solve(m, valid, sol);
  std::vector<Eigen::Affine3d> global;
  forward_kinematics(s, frame, global);
  EXPECT_LT((sol.positions.row(0).transpose() - global[0].translation()).norm(), 1e-9);
  EXPECT_LT((sol.rotations[0] - global[0].linear()).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((sol.positions.row(1).transpose() - global[1].translation()).norm(), 1e-9);
  EXPECT_EQ(sol.state[0], JointState::kSolved);
  EXPECT_EQ(sol.state[2], JointState::kUnsolved);
}

TEST(MarkerSolver, OcclusionUsesRemainingMarkersThenHoldsAndInterpolates) {
  const Skeleton s = arm();
  const MarkerBinding b = bind_marker_set(parse_marker_set(kSet, "arm.yaml"), s, 0.01);
  std::vector<Eigen::MatrixX3d> markers;
  std::vector<std::vector<std::uint8_t>> valid;
  std::vector<Eigen::MatrixX3d> truth;
  for (int t = 0; t < 20; ++t) {
    std::vector<double> frame = {0.1 * t, 0, 0, 0, 0, 0, 0, 0, 0};
    markers.push_back(virtual_markers(b, frame));
    truth.push_back(joint_positions(s, frame));
    std::vector<std::uint8_t> v(5, 1);
    if (t >= 5 && t < 8) v[3] = 0;           // one elbow marker occluded
    if (t >= 10 && t < 12) v[3] = v[4] = 0;  // both: a gap of 2 (<= 3)
    if (t >= 14 && t < 19) v[3] = v[4] = 0;  // a gap of 5 (> 3)
    valid.push_back(v);
  }
  const auto sol = solve_markers(b, markers, valid);
  EXPECT_EQ(sol[6].state[1], JointState::kPartial);
  EXPECT_LT((sol[6].positions.row(1) - truth[6].row(1)).norm(), 1e-9);  // pure translation
  EXPECT_EQ(sol[10].state[1], JointState::kInterpolated);
  EXPECT_LT((sol[11].positions.row(1) - truth[11].row(1)).norm(), 1e-9);  // linear motion
  EXPECT_EQ(sol[15].state[1], JointState::kHeld);
  EXPECT_EQ(sol[18].state[1], JointState::kMissing);
  EXPECT_EQ(sol[19].state[1], JointState::kSolved);
  // Held means the last solved position.
  EXPECT_EQ(sol[16].positions.row(1), sol[13].positions.row(1));
}

TEST(MarkerSet, BuiltInCmuSetBindsByName) {
  const MarkerSet set = cmu31_marker_set();
  EXPECT_EQ(set.name, "cmu-31");
  EXPECT_EQ(set.joints.size(), 31u);
  Skeleton s = arm();
  EXPECT_THROW(bind_marker_set(set, s), Error);
}

TEST(MarkerSet, HierarchyGivesAPositionSkeleton) {
  const MarkerSet set = cmu31_marker_set();
  const Skeleton s = skeleton_from_hierarchy(set);
  ASSERT_EQ(s.size(), 31);
  EXPECT_EQ(s.joint(0).name, "Hips");
  EXPECT_EQ(s.joint(s.find("LeftFoot")).parent, s.find("LeftLeg"));
  Eigen::MatrixX3d p = Eigen::MatrixX3d::Random(31, 3);
  const std::vector<double> frame = hierarchy_frame(s, p);
  EXPECT_LT((joint_positions(s, frame) - p).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_THROW(skeleton_from_hierarchy(parse_marker_set(kSet, "arm.yaml")), Error);
  std::string key;
  EXPECT_EQ(config_error_line(std::string(kSet) + "hierarchy:\n  - {joint: a, parent: b}\n", &key),
            15u);
  EXPECT_EQ(key, "hierarchy[0].parent");
}
