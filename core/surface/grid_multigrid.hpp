#pragma once
// Geometric multigrid for the 7-point Laplacian on a masked regular grid, with many right-hand
// sides at once: the solver behind harmonic coordinates when the cage interior is too large for
// a direct factorisation (fill grows like n^2 on a 3D grid, docs/performance.md).
//
// The operator is L = 6 on the diagonal and -1 for each of the 6 neighbours that is also an
// unknown (the grid points where `inside` is set); every other neighbour is a homogeneous
// Dirichlet point (the caller folds its boundary values into the right-hand side). L is SPD.
//
// Solver: flexible (Polak-Ribiere) conjugate gradients, one per column but advanced together in
// blocks so every sweep streams all columns of a grid point at once (storage is column-contiguous
// per grid point), in double, preconditioned by one symmetric V-cycle in float (half the memory
// traffic; the flexible form tolerates the rounding making it not exactly linear):
//  - levels: vertex-centred coarsening (coarse point I sits on fine point 2I), a coarse point is
//    an unknown when its fine point is: the coarse boundary then stays within half a coarse cell
//    of the fine one on every level (taking a coarse point when any fine unknown restricts to
//    it grows the domain by a cell per level: 30 iterations instead of 12 on a 69^3 box);
//  - smoothing: red-black Gauss-Seidel, red then black before the coarse correction and black
//    then red after it (the V-cycle stays symmetric, as CG needs);
//  - transfers: full weighting (27 points) and its transpose, trilinear interpolation;
//  - coarse operators: the same 7-point stencil rediscretised on the coarse mask;
//  - coarsest level: a sparse Cholesky factor (Eigen's simplicial LLT).
// Written here rather than taken from a package: Debian's multigrid libraries (hypre, Trilinos
// ML, PETSc) are MPI stacks of algebraic multigrid that solve one vector at a time; the grid is
// regular and the right-hand sides come by the hundred.
#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <cstdint>
#include <functional>

#include <memory>
#include <vector>

namespace toonstage::surface {

struct MultigridOptions {
  double tolerance = 1e-8;   // per column: ||b - L x|| <= tolerance * ||b||
  int max_iterations = 200;  // CG iterations per block of columns
  int smoothing = 2;         // red-black sweeps before and after each coarse correction
  int coarsest = 4000;       // unknowns at or below which a level is solved directly
  int block = 8;             // columns advanced together, at most 16
  // Threads, each on its own block of columns (0: one per hardware thread). Memory grows with
  // threads x block: about 6 x unknowns x block doubles each.
  int threads = 0;
};

struct MultigridStats {
  std::vector<int> level_unknowns;  // finest first
  int iterations = 0;               // CG iterations, the most any block needed
  double residual = 0;              // the largest relative residual of any column at the end
  double setup_seconds = 0;
};

class GridMultigrid {
 public:
  // dims: grid points per axis; inside: dims.prod() flags (x fastest, then y, then z). The
  // unknowns are the set flags, numbered in that order. Points on the grid's outer layer must
  // not be set. cut (empty, or one per point): bit d set removes the coupling to neighbour d
  // (-x, +x, -y, +y, -z, +z), which then counts as a Dirichlet point, as across a thin gap of
  // the domain; it must be symmetric. The coarse levels ignore cuts (CG makes up for it).
  // Throws std::invalid_argument for bad options or no unknown.
  GridMultigrid(const Eigen::Vector3i& dims, const std::vector<char>& inside,
                const MultigridOptions& options = {}, const std::vector<std::uint8_t>& cut = {});
  ~GridMultigrid();
  GridMultigrid(const GridMultigrid&) = delete;
  GridMultigrid& operator=(const GridMultigrid&) = delete;

  int unknowns() const;
  const MultigridStats& stats() const;

  // X = L^-1 B to the tolerance, a block of columns at a time: sink(c0, Xb) gets columns
  // [c0, c0 + Xb.cols()) of X (#unknowns rows), once each, in no set order and never two calls
  // at once. So the whole X (#unknowns by #handles: 290 MB on a 69^3 box) is never held.
  // Updates stats() (iterations and residual: the worst block of this and earlier calls).
  using BlockSink = std::function<void(Eigen::Index c0, const Eigen::MatrixXd& Xb)>;
  void solve(const Eigen::SparseMatrix<double>& B, const BlockSink& sink);
  // Convenience for small problems: all of X at once.
  void solve(const Eigen::MatrixXd& B, Eigen::MatrixXd& X);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace toonstage::surface
