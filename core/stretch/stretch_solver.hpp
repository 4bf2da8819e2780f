#pragma once
// The stretchable skeletal optimisation of the paper's §3.2.
//
// Skeletal Laplacian (§3.1, uniform): L_S[i,i] = 1, L_S[i,j] = −1/d_i for every bone (i,j),
// d_i the number of bones at joint i. Per frame, with δ = L_S·p̃ the Laplacian coordinates of the
// pre-animated (cartoon-filtered) pose p̃ (#J by 3) and targets q_l for the constrained joints C:
//
//   p̂ = argmin Σ_{l∈C} w_l‖q_l − p̂_l‖² + Σ_i ‖L_S(p̂)_i − δ_i‖²
//
// with the root held at p̃_root by default (eliminated from the unknowns, so it is exact). The
// normal matrix  A = L_uᵀL_u + Σ w_l e_l e_lᵀ  depends only on the constraint set (joints and
// weights), so it is factorised once (Eigen SimplicialLDLT) and each frame is a sparse product
// plus a back-substitution with three right-hand sides (x, y, z). Factorisations are cached per
// constraint set, so switching between a few sets never refactors.
#include "core/motion/skeleton.hpp"

#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace toonstage::stretch {

// Uniform skeletal Laplacian of `joints` joints connected by `bones` (parent, child) pairs.
Eigen::SparseMatrix<double> skeletal_laplacian(int joints,
                                               const std::vector<std::pair<int, int>>& bones);
Eigen::SparseMatrix<double> skeletal_laplacian(const motion::Skeleton& skeleton);

// Which joints are constrained this frame, and how strongly. Order is irrelevant.
struct ConstraintSet {
  std::vector<int> joints;
  std::vector<double> weights;  // one per joint, > 0
  bool operator<(const ConstraintSet& o) const {
    return joints != o.joints ? joints < o.joints : weights < o.weights;
  }
  bool operator==(const ConstraintSet& o) const = default;
};

struct SolveStatus {
  enum class Code { kOk, kInvalidInput, kSingular };
  Code code = Code::kOk;
  std::string message;
  bool ok() const { return code == Code::kOk; }
};

struct SolverOptions {
  bool fix_root = true;
  int root = 0;
  std::size_t cache_size = 16;  // factorisations kept (distinct constraint sets)
};

class StretchSolver {
 public:
  StretchSolver(const motion::Skeleton& skeleton, SolverOptions options = {});
  StretchSolver(int joints, const std::vector<std::pair<int, int>>& bones,
                SolverOptions options = {});

  int joints() const { return n_; }
  const Eigen::SparseMatrix<double>& laplacian() const { return L_; }

  // Makes `set` current, factorising it unless it is cached. Joints out of range, duplicate
  // joints, non-positive or non-finite weights give kInvalidInput; a system without a unique
  // solution (root free and no constraint) gives kSingular.
  SolveStatus set_constraints(const ConstraintSet& set);
  const ConstraintSet& constraints() const { return current_; }

  // One frame: `filtered` #J by 3 (the pre-animated pose, also the source of δ), `targets`
  // #C by 3 in the order of constraints().joints. Writes #J by 3 into `out`.
  SolveStatus solve(const Eigen::MatrixX3d& filtered, const Eigen::MatrixX3d& targets,
                    Eigen::MatrixX3d& out);

  // Number of factorisations done so far (for tests and statistics).
  std::int64_t factorisations() const { return factorisations_; }

  // The objective of the problem above for a candidate `p` (used by tests).
  double objective(const Eigen::MatrixX3d& filtered, const Eigen::MatrixX3d& targets,
                   const Eigen::MatrixX3d& p) const;

 private:
  struct Factor {
    ConstraintSet set;
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
    std::vector<int> unknown_of_joint;  // −1 for the fixed root
    std::int64_t last_use = 0;
    // The factor P·A·Pᵀ = L·D·Lᵀ as arrays (L unit lower, strictly-lower part in CSC).
    std::vector<int> col_start, row, perm;
    std::vector<double> val, inv_d;
  };
  void back_substitute(const Factor& f);

  void init(int joints, const std::vector<std::pair<int, int>>& bones);

  int n_ = 0;
  SolverOptions options_;
  Eigen::SparseMatrix<double> L_;
  Eigen::SparseMatrix<double> Lu_;  // L with the root column removed (when fixed)
  Eigen::SparseMatrix<double> LuT_;
  Eigen::SparseMatrix<double> N_;  // LuᵀLu
  Eigen::VectorXd Lroot_;          // the root column of L
  std::map<ConstraintSet, std::unique_ptr<Factor>> cache_;
  Factor* active_ = nullptr;
  ConstraintSet current_;
  std::int64_t factorisations_ = 0;
  std::int64_t uses_ = 0;
  // Per-frame scratch, sized once.
  Eigen::MatrixX3d delta_;
  Eigen::MatrixX3d rhs_;
  Eigen::MatrixX3d x_;
  std::vector<double> y_;
};

// Dense reference: the same problem solved from scratch with a dense QR of the stacked system
// (what the sparse solver is checked and benchmarked against).
Eigen::MatrixX3d dense_reference_solve(const Eigen::SparseMatrix<double>& laplacian,
                                       const Eigen::MatrixX3d& filtered, const ConstraintSet& set,
                                       const Eigen::MatrixX3d& targets, bool fix_root,
                                       int root = 0);

// The paper's optional post-pass: `iterations` of the [1/4 1/2 1/4] smoothing convolution over
// time on every joint trajectory; the first and last frames stay. `frames` holds one #J by 3 pose
// per frame.
void temporal_smooth(std::vector<Eigen::MatrixX3d>& frames, int iterations);

}  // namespace toonstage::stretch
