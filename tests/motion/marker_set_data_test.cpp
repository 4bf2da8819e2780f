// The default CMU marker set against the real CMU clips of tests/data.
#include "core/motion/bvh.hpp"
#include "core/motion/marker_set.hpp"
#include "tests/support/test_data.hpp"

#include <gtest/gtest.h>

#include <random>

using namespace toonstage;
using namespace toonstage::motion;

TEST(CmuMarkerSet, SolvesEveryJointOfTheCmuClipsBack) {
  for (const char* file : {"bvh/cmu_02_04_jump.bvh", "bvh/cmu_12_01_walk.bvh"}) {
    auto f = test::shared_data_file(file);
    if (!f) GTEST_SKIP() << test::skip_reason();
    const MotionClip clip = read_bvh(*f);
    const MarkerSet set = load_marker_set(test::source_dir() / "config/marker-sets/cmu-31.yaml");
    EXPECT_EQ(set.markers.size(), cmu31_marker_set().markers.size());
    const MarkerBinding b = bind_marker_set(set, clip.skeleton, kCmuMetresPerUnit);
    MarkerSolver solver(b);
    JointSolution sol;
    const std::vector<std::uint8_t> valid(set.markers.size(), 1);
    double worst = 0.0;
    for (int t = 0; t < clip.frame_count(); t += 7) {
      solver.solve(virtual_markers(b, clip.frame(t)), valid, sol);
      const Eigen::MatrixX3d p = joint_positions(clip.skeleton, clip.frame(t));
      for (int j : clip.skeleton.animated_joints()) {
        ASSERT_EQ(sol.state[static_cast<std::size_t>(j)], JointState::kSolved)
            << clip.skeleton.joint(j).name;
        worst = std::max(worst, (sol.positions.row(j) - p.row(j)).norm());
      }
    }
    EXPECT_LT(worst, 1e-9) << file;
  }
}

TEST(CmuMarkerSet, RandomOcclusionStaysClose) {
  auto f = test::shared_data_file("bvh/cmu_02_04_jump.bvh");
  if (!f) GTEST_SKIP() << test::skip_reason();
  const MotionClip clip = read_bvh(*f);
  const MarkerBinding b = bind_marker_set(cmu31_marker_set(), clip.skeleton, kCmuMetresPerUnit);
  std::mt19937 rng(7);
  std::bernoulli_distribution drop(0.1);
  std::vector<Eigen::MatrixX3d> markers;
  std::vector<std::vector<std::uint8_t>> valid;
  for (int t = 0; t < clip.frame_count(); ++t) {
    markers.push_back(virtual_markers(b, clip.frame(t)));
    std::vector<std::uint8_t> v(b.labels.size());
    for (auto& x : v) x = drop(rng) ? 0 : 1;
    valid.push_back(v);
  }
  const auto sol = solve_markers(b, markers, valid);
  double worst = 0.0;
  int partial = 0;
  for (int t = 1; t < clip.frame_count(); ++t) {
    const Eigen::MatrixX3d p = joint_positions(clip.skeleton, clip.frame(t));
    for (int j : clip.skeleton.animated_joints()) {
      worst =
          std::max(worst, (sol[static_cast<std::size_t>(t)].positions.row(j) - p.row(j)).norm());
      partial += sol[static_cast<std::size_t>(t)].state[static_cast<std::size_t>(j)] ==
                 JointState::kPartial;
    }
  }
  EXPECT_GT(partial, 100);
  // 10% dropout at 120 Hz: stale offsets over a frame or two cost well under a bone length
  // (the shin is ~7 units here).
  EXPECT_LT(worst, 1.0);
}
