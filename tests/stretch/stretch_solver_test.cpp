#include "core/stretch/stretch_solver.hpp"

#include <gtest/gtest.h>

#include <random>

using namespace toonstage;
using namespace toonstage::stretch;

namespace {

// A random tree of `n` joints (parent < child), like a skeleton's bone list.
std::vector<std::pair<int, int>> random_tree(int n, std::mt19937& rng) {
  std::vector<std::pair<int, int>> bones;
  for (int j = 1; j < n; ++j) {
    std::uniform_int_distribution<int> p(std::max(0, j - 4), j - 1);
    bones.emplace_back(p(rng), j);
  }
  return bones;
}

Eigen::MatrixX3d random_pose(int n, std::mt19937& rng) {
  std::normal_distribution<double> d(0.0, 1.0);
  Eigen::MatrixX3d p(n, 3);
  for (int i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) p(i, a) = d(rng);
  }
  return p;
}

// Gradient of the objective with respect to the free joints (all but a fixed root).
Eigen::MatrixX3d gradient(const Eigen::SparseMatrix<double>& L, const Eigen::MatrixX3d& filtered,
                          const ConstraintSet& set, const Eigen::MatrixX3d& targets,
                          const Eigen::MatrixX3d& p, bool fix_root) {
  Eigen::MatrixX3d g = 2.0 * (Eigen::SparseMatrix<double>(L.transpose()) * (L * p - L * filtered));
  for (std::size_t i = 0; i < set.joints.size(); ++i) {
    g.row(set.joints[i]) +=
        2.0 * set.weights[i] * (p.row(set.joints[i]) - targets.row(static_cast<Eigen::Index>(i)));
  }
  if (fix_root) g.row(0).setZero();
  return g;
}

}  // namespace

TEST(SkeletalLaplacian, UniformWeightsOfThePaper) {
  // Chain 0-1-2 plus 1-3: degrees 1, 3, 1, 1.
  const auto L = Eigen::MatrixXd(skeletal_laplacian(4, {{0, 1}, {1, 2}, {1, 3}}));
  EXPECT_DOUBLE_EQ(L(0, 0), 1.0);
  EXPECT_DOUBLE_EQ(L(0, 1), -1.0);
  EXPECT_DOUBLE_EQ(L(1, 0), -1.0 / 3.0);
  EXPECT_DOUBLE_EQ(L(1, 2), -1.0 / 3.0);
  EXPECT_DOUBLE_EQ(L(2, 3), 0.0);
  EXPECT_LT(L.rowwise().sum().cwiseAbs().maxCoeff(), 1e-15);  // translations are its null space
  EXPECT_THROW(skeletal_laplacian(2, {{0, 5}}), std::invalid_argument);
}

TEST(StretchSolver, WithoutConstraintsReproducesThePose) {
  std::mt19937 rng(1);
  const auto bones = random_tree(31, rng);
  StretchSolver s(31, bones);
  const Eigen::MatrixX3d p = random_pose(31, rng);
  Eigen::MatrixX3d out;
  ASSERT_TRUE(s.solve(p, Eigen::MatrixX3d(0, 3), out).ok());
  EXPECT_LT((out - p).cwiseAbs().maxCoeff(), 1e-10);
}

TEST(StretchSolver, MatchesDenseReferenceAndGradientVanishes) {
  std::mt19937 rng(2);
  for (bool fix_root : {true, false}) {
    const auto bones = random_tree(31, rng);
    SolverOptions o;
    o.fix_root = fix_root;
    StretchSolver s(31, bones, o);
    ConstraintSet set{{5, 12, 20, 27, 30}, {1.0, 2.0, 0.5, 10.0, 1.0}};
    ASSERT_TRUE(s.set_constraints(set).ok());
    for (int frame = 0; frame < 20; ++frame) {
      const Eigen::MatrixX3d p = random_pose(31, rng);
      Eigen::MatrixX3d q(5, 3);
      for (int i = 0; i < 5; ++i) q.row(i) = p.row(set.joints[static_cast<std::size_t>(i)]) * 1.3;
      Eigen::MatrixX3d out;
      ASSERT_TRUE(s.solve(p, q, out).ok());
      const Eigen::MatrixX3d ref = dense_reference_solve(s.laplacian(), p, set, q, fix_root);
      EXPECT_LT((out - ref).cwiseAbs().maxCoeff(), 1e-9) << frame;
      EXPECT_LT(gradient(s.laplacian(), p, set, q, out, fix_root).cwiseAbs().maxCoeff(), 1e-9);
      if (fix_root) {
        EXPECT_EQ(out.row(0), p.row(0));
      }
      // The optimum beats nearby candidates.
      Eigen::MatrixX3d nudged = out;
      nudged(7, 1) += 1e-3;
      EXPECT_LT(s.objective(p, q, out), s.objective(p, q, nudged));
    }
    EXPECT_EQ(s.factorisations(), 1);
  }
}

TEST(StretchSolver, FactorisesOncePerConstraintSet) {
  std::mt19937 rng(3);
  StretchSolver s(20, random_tree(20, rng));
  const ConstraintSet a{{3, 9}, {1.0, 1.0}};
  const ConstraintSet b{{4}, {5.0}};
  const Eigen::MatrixX3d p = random_pose(20, rng);
  Eigen::MatrixX3d out;
  for (int frame = 0; frame < 10; ++frame) {
    const ConstraintSet& set = frame % 2 ? a : b;
    ASSERT_TRUE(s.set_constraints(set).ok());
    const Eigen::MatrixX3d q = Eigen::MatrixX3d::Ones(static_cast<int>(set.joints.size()), 3);
    ASSERT_TRUE(s.solve(p, q, out).ok());
  }
  EXPECT_EQ(s.factorisations(), 2);
}

TEST(StretchSolver, ReportsBadInputAsStatus) {
  std::mt19937 rng(4);
  StretchSolver s(10, random_tree(10, rng));
  EXPECT_EQ(s.set_constraints({{10}, {1.0}}).code, SolveStatus::Code::kInvalidInput);
  EXPECT_EQ(s.set_constraints({{2, 2}, {1.0, 1.0}}).code, SolveStatus::Code::kInvalidInput);
  EXPECT_EQ(s.set_constraints({{2}, {0.0}}).code, SolveStatus::Code::kInvalidInput);
  EXPECT_EQ(s.set_constraints({{2}, {1.0, 2.0}}).code, SolveStatus::Code::kInvalidInput);
  ASSERT_TRUE(s.set_constraints({{2}, {1.0}}).ok());
  Eigen::MatrixX3d out;
  EXPECT_EQ(s.solve(random_pose(9, rng), Eigen::MatrixX3d::Zero(1, 3), out).code,
            SolveStatus::Code::kInvalidInput);
  Eigen::MatrixX3d nan_pose = random_pose(10, rng);
  nan_pose(3, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(s.solve(nan_pose, Eigen::MatrixX3d::Zero(1, 3), out).code,
            SolveStatus::Code::kInvalidInput);

  SolverOptions free;
  free.fix_root = false;
  StretchSolver f(10, random_tree(10, rng), free);
  EXPECT_EQ(f.set_constraints({}).code, SolveStatus::Code::kSingular);
  EXPECT_TRUE(f.set_constraints({{4}, {1.0}}).ok());
}

TEST(TemporalSmooth, KeepsEndsAndLinearMotion) {
  std::vector<Eigen::MatrixX3d> frames;
  for (int t = 0; t < 30; ++t) frames.push_back(Eigen::MatrixX3d::Constant(4, 3, 0.5 * t));
  frames[15](2, 1) += 1.0;  // a spike
  auto smoothed = frames;
  temporal_smooth(smoothed, 5);
  EXPECT_EQ(smoothed.front(), frames.front());
  EXPECT_EQ(smoothed.back(), frames.back());
  EXPECT_NEAR(smoothed[5](0, 0), 2.5, 1e-12);
  EXPECT_LT(smoothed[15](2, 1) - 7.5, 0.5);
  EXPECT_GT(smoothed[15](2, 1) - 7.5, 0.0);
}
