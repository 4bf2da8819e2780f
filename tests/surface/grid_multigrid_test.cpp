#include "core/surface/grid_multigrid.hpp"

#include <gtest/gtest.h>

#include <Eigen/SparseCore>

#include <random>

using namespace toonstage;

namespace {

struct Mask {
  Eigen::Vector3i dims;
  std::vector<char> inside;
  std::int64_t id(int i, int j, int k) const { return i + dims.x() * (j + dims.y() * k); }
};

// Two balls joined by a tube one grid point thick: an irregular mask whose thin part vanishes
// on the coarse levels (the preconditioner is then poor there, CG must still converge).
Mask dumbbell() {
  Mask m;
  m.dims = {41, 21, 21};
  m.inside.assign(static_cast<std::size_t>(m.dims.prod()), 0);
  for (int k = 1; k < m.dims.z() - 1; ++k) {
    for (int j = 1; j < m.dims.y() - 1; ++j) {
      for (int i = 1; i < m.dims.x() - 1; ++i) {
        const Eigen::Vector3d p(i, j, k);
        const bool ball = (p - Eigen::Vector3d(10, 10, 10)).norm() < 8.5 ||
                          (p - Eigen::Vector3d(30, 10, 10)).norm() < 8.5;
        const bool tube = j == 10 && k == 10;
        m.inside[static_cast<std::size_t>(m.id(i, j, k))] = ball || tube ? 1 : 0;
      }
    }
  }
  return m;
}

// The operator the multigrid solves, assembled: 6 on the diagonal, -1 per interior neighbour.
Eigen::SparseMatrix<double> laplacian(const Mask& m) {
  std::vector<std::int64_t> index(m.inside.size(), -1);
  std::int64_t n = 0;
  for (std::size_t p = 0; p < m.inside.size(); ++p)
    if (m.inside[p]) index[p] = n++;
  std::vector<Eigen::Triplet<double>> t;
  for (int k = 0; k < m.dims.z(); ++k) {
    for (int j = 0; j < m.dims.y(); ++j) {
      for (int i = 0; i < m.dims.x(); ++i) {
        const auto row = index[static_cast<std::size_t>(m.id(i, j, k))];
        if (row < 0) continue;
        t.emplace_back(row, row, 6.0);
        const int q[6][3] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k},
                             {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
        for (const auto& a : q) {
          const auto col = index[static_cast<std::size_t>(m.id(a[0], a[1], a[2]))];
          if (col >= 0) t.emplace_back(row, col, -1.0);
        }
      }
    }
  }
  Eigen::SparseMatrix<double> L(n, n);
  L.setFromTriplets(t.begin(), t.end());
  return L;
}

}  // namespace

TEST(GridMultigrid, SolvesTheMaskedLaplacianToTheTolerance) {
  const Mask m = dumbbell();
  surface::MultigridOptions o;
  o.coarsest = 200;  // several levels even on this small grid
  surface::GridMultigrid mg(m.dims, m.inside, o);
  ASSERT_GE(mg.stats().level_unknowns.size(), 3u);
  const auto L = laplacian(m);
  ASSERT_EQ(L.rows(), mg.unknowns());
  // 11 columns: one full block of 8 and a padded one of 3.
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixXd B(L.rows(), 11);
  for (Eigen::Index i = 0; i < B.size(); ++i) B.data()[i] = u(rng);
  B.col(4).setZero();  // a zero right-hand side has the zero solution
  Eigen::MatrixXd X;
  mg.solve(B, X);
  for (Eigen::Index c = 0; c < B.cols(); ++c) {
    const double b = B.col(c).norm();
    const double r = (B.col(c) - L * X.col(c)).norm();
    if (b == 0) {
      EXPECT_EQ(X.col(c).norm(), 0.0);
    } else {
      EXPECT_LE(r, 1.5 * o.tolerance * b) << "column " << c;
    }
  }
  EXPECT_LE(mg.stats().residual, o.tolerance);
  EXPECT_GT(mg.stats().iterations, 1);
  EXPECT_LT(mg.stats().iterations, 60);
}

TEST(GridMultigrid, ThreadsAndBlocksGiveTheSameAnswer) {
  const Mask m = dumbbell();
  surface::MultigridOptions o;
  o.coarsest = 200;
  o.threads = 1;
  surface::GridMultigrid one(m.dims, m.inside, o);
  o.threads = 2;
  surface::GridMultigrid two(m.dims, m.inside, o);
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(one.unknowns(), 20);
  for (Eigen::Index c = 0; c < B.cols(); ++c) B(c * 37 % B.rows(), c) = 1.0;
  Eigen::MatrixXd X1, X2;
  one.solve(B, X1);
  two.solve(B, X2);
  EXPECT_EQ(X1, X2);  // each block is solved the same way whichever thread takes it
}

TEST(GridMultigrid, RejectsBadMasks) {
  Mask m = dumbbell();
  EXPECT_THROW(surface::GridMultigrid(m.dims, std::vector<char>(10, 1)), std::invalid_argument);
  std::fill(m.inside.begin(), m.inside.end(), 0);
  EXPECT_THROW(surface::GridMultigrid(m.dims, m.inside), std::invalid_argument);
  m.inside[0] = 1;  // on the outer layer
  EXPECT_THROW(surface::GridMultigrid(m.dims, m.inside), std::invalid_argument);
}
