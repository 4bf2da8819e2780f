#include "core/stretch/stretch_solver.hpp"

#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

namespace toonstage::stretch {

Eigen::SparseMatrix<double> skeletal_laplacian(int joints,
                                               const std::vector<std::pair<int, int>>& bones) {
  std::vector<int> degree(static_cast<std::size_t>(joints), 0);
  for (const auto& [a, b] : bones) {
    if (a < 0 || b < 0 || a >= joints || b >= joints || a == b) {
      throw std::invalid_argument("skeletal_laplacian: bad bone");
    }
    ++degree[static_cast<std::size_t>(a)];
    ++degree[static_cast<std::size_t>(b)];
  }
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<std::size_t>(joints) + 2 * bones.size());
  for (int i = 0; i < joints; ++i) t.emplace_back(i, i, 1.0);
  for (const auto& [a, b] : bones) {
    t.emplace_back(a, b, -1.0 / degree[static_cast<std::size_t>(a)]);
    t.emplace_back(b, a, -1.0 / degree[static_cast<std::size_t>(b)]);
  }
  Eigen::SparseMatrix<double> L(joints, joints);
  L.setFromTriplets(t.begin(), t.end());
  return L;
}

Eigen::SparseMatrix<double> skeletal_laplacian(const motion::Skeleton& skeleton) {
  return skeletal_laplacian(skeleton.size(), skeleton.bones());
}

StretchSolver::StretchSolver(const motion::Skeleton& skeleton, SolverOptions options)
    : options_(options) {
  init(skeleton.size(), skeleton.bones());
}

StretchSolver::StretchSolver(int joints, const std::vector<std::pair<int, int>>& bones,
                             SolverOptions options)
    : options_(options) {
  init(joints, bones);
}

void StretchSolver::init(int joints, const std::vector<std::pair<int, int>>& bones) {
  if (joints < 1) throw std::invalid_argument("StretchSolver: no joints");
  if (options_.fix_root && (options_.root < 0 || options_.root >= joints)) {
    throw std::invalid_argument("StretchSolver: root out of range");
  }
  n_ = joints;
  L_ = skeletal_laplacian(joints, bones);
  if (options_.fix_root) {
    // Drop the root column: L·p = L_u·p_u + L_root·p_root.
    const int r = options_.root;
    std::vector<Eigen::Triplet<double>> t;
    Lroot_ = Eigen::VectorXd::Zero(n_);
    for (int k = 0; k < L_.outerSize(); ++k) {
      for (Eigen::SparseMatrix<double>::InnerIterator it(L_, k); it; ++it) {
        const int col = static_cast<int>(it.col());
        if (col == r) {
          Lroot_[it.row()] = it.value();
        } else {
          t.emplace_back(static_cast<int>(it.row()), col < r ? col : col - 1, it.value());
        }
      }
    }
    Lu_.resize(n_, n_ - 1);
    Lu_.setFromTriplets(t.begin(), t.end());
  } else {
    Lu_ = L_;
  }
  LuT_ = Lu_.transpose();
  N_ = LuT_ * Lu_;
  delta_.resize(n_, 3);
  rhs_.resize(Lu_.cols(), 3);
  x_.resize(Lu_.cols(), 3);
}

SolveStatus StretchSolver::set_constraints(const ConstraintSet& set) {
  if (active_ && set == current_) return {};
  if (set.joints.size() != set.weights.size()) {
    return {SolveStatus::Code::kInvalidInput, "constraint joints and weights differ in count"};
  }
  std::set<int> seen;
  for (std::size_t i = 0; i < set.joints.size(); ++i) {
    const int j = set.joints[i];
    if (j < 0 || j >= n_) {
      return {SolveStatus::Code::kInvalidInput,
              "constraint joint " + std::to_string(j) + " out of range"};
    }
    if (!seen.insert(j).second) {
      return {SolveStatus::Code::kInvalidInput,
              "joint " + std::to_string(j) + " constrained twice"};
    }
    if (!(set.weights[i] > 0.0) || !std::isfinite(set.weights[i])) {
      return {SolveStatus::Code::kInvalidInput, "constraint weights must be positive and finite"};
    }
  }
  ++uses_;
  auto it = cache_.find(set);
  if (it == cache_.end()) {
    auto f = std::make_unique<Factor>();
    f->set = set;
    const int r = options_.fix_root ? options_.root : -1;
    f->unknown_of_joint.resize(static_cast<std::size_t>(n_));
    for (int j = 0; j < n_; ++j) {
      f->unknown_of_joint[static_cast<std::size_t>(j)] =
          j == r ? -1 : (r >= 0 && j > r ? j - 1 : j);
    }
    Eigen::SparseMatrix<double> A = N_;
    for (std::size_t i = 0; i < set.joints.size(); ++i) {
      const int u = f->unknown_of_joint[static_cast<std::size_t>(set.joints[i])];
      if (u >= 0) A.coeffRef(u, u) += set.weights[i];
    }
    if (A.rows() > 0) {
      f->ldlt.compute(A);
      if (f->ldlt.info() != Eigen::Success) {
        return {SolveStatus::Code::kSingular,
                "normal equations are singular (free root and no constraint?)"};
      }
      // LDLT of a semi-definite matrix can "succeed" with a zero pivot; check.
      const auto d = f->ldlt.vectorD();
      if (d.size() > 0 && d.minCoeff() <= 1e-12 * std::max(1.0, d.maxCoeff())) {
        return {SolveStatus::Code::kSingular,
                "normal equations are singular (free root and no constraint?)"};
      }
    }
    if (A.rows() > 0) {
      // Keep the factor as plain arrays for the per-frame solve (see back_substitute).
      const auto& Lf = f->ldlt.matrixL().nestedExpression();
      f->col_start.assign(Lf.outerIndexPtr(), Lf.outerIndexPtr() + Lf.outerSize() + 1);
      f->row.assign(Lf.innerIndexPtr(), Lf.innerIndexPtr() + Lf.nonZeros());
      f->val.assign(Lf.valuePtr(), Lf.valuePtr() + Lf.nonZeros());
      const auto d = f->ldlt.vectorD();
      f->inv_d.resize(static_cast<std::size_t>(d.size()));
      for (Eigen::Index i = 0; i < d.size(); ++i)
        f->inv_d[static_cast<std::size_t>(i)] = 1.0 / d[i];
      const auto& P = f->ldlt.permutationP().indices();
      f->perm.assign(P.data(), P.data() + P.size());
    }
    ++factorisations_;
    if (cache_.size() >= std::max<std::size_t>(1, options_.cache_size)) {
      auto oldest = std::min_element(cache_.begin(), cache_.end(), [](auto& a, auto& b) {
        return a.second->last_use < b.second->last_use;
      });
      if (oldest->second.get() == active_) active_ = nullptr;
      cache_.erase(oldest);
    }
    it = cache_.emplace(set, std::move(f)).first;
  }
  it->second->last_use = uses_;
  active_ = it->second.get();
  current_ = set;
  return {};
}

SolveStatus StretchSolver::solve(const Eigen::MatrixX3d& filtered, const Eigen::MatrixX3d& targets,
                                 Eigen::MatrixX3d& out) {
  if (!active_) {
    const SolveStatus s = set_constraints(current_);
    if (!s.ok()) return s;
  }
  if (filtered.rows() != n_ ||
      targets.rows() != static_cast<Eigen::Index>(current_.joints.size())) {
    return {SolveStatus::Code::kInvalidInput, "pose or target rows do not match"};
  }
  if (!filtered.allFinite() || !targets.allFinite()) {
    return {SolveStatus::Code::kInvalidInput, "non-finite pose or target"};
  }
  // Lᵤᵀ(δ − L_root·p̃_root) = LᵤᵀLᵤ·p̃ᵤ since δ = L·p̃: one sparse product with the precomputed
  // N = LᵤᵀLᵤ.
  if (!options_.fix_root) {
    rhs_.noalias() = N_ * filtered;
  } else if (options_.root == 0) {
    rhs_.noalias() = N_ * filtered.bottomRows(n_ - 1);
  } else {
    for (int j = 0, k = 0; j < n_; ++j) {
      if (j != options_.root) delta_.row(k++) = filtered.row(j);
    }
    rhs_.noalias() = N_ * delta_.topRows(n_ - 1);
  }
  for (std::size_t i = 0; i < current_.joints.size(); ++i) {
    const int u = active_->unknown_of_joint[static_cast<std::size_t>(current_.joints[i])];
    if (u >= 0) rhs_.row(u) += current_.weights[i] * targets.row(static_cast<Eigen::Index>(i));
  }
  out.resize(n_, 3);
  if (rhs_.rows() > 0) back_substitute(*active_);
  for (int j = 0; j < n_; ++j) {
    const int u = active_->unknown_of_joint[static_cast<std::size_t>(j)];
    if (u < 0) {
      out.row(j) = filtered.row(j);
    } else {
      out.row(j) = x_.row(u);
    }
  }
  return {};
}

void StretchSolver::back_substitute(const Factor& f) {
  // x = Pᵀ·L⁻ᵀ·D⁻¹·L⁻¹·P·b on the factor's CSC arrays with the three right-hand sides
  // interleaved: the same arithmetic as SimplicialLDLT::solve without its per-column passes.
  const auto m = static_cast<std::size_t>(rhs_.rows());
  y_.resize(3 * m);
  for (std::size_t i = 0; i < m; ++i) {
    const auto pi = static_cast<std::size_t>(f.perm[i]);
    for (int a = 0; a < 3; ++a)
      y_[3 * pi + static_cast<std::size_t>(a)] = rhs_(static_cast<Eigen::Index>(i), a);
  }
  double* y = y_.data();
  for (std::size_t j = 0; j < m; ++j) {
    const double y0 = y[3 * j], y1 = y[3 * j + 1], y2 = y[3 * j + 2];
    for (int k = f.col_start[j]; k < f.col_start[j + 1]; ++k) {
      const auto i = static_cast<std::size_t>(f.row[static_cast<std::size_t>(k)]);
      const double v = f.val[static_cast<std::size_t>(k)];
      y[3 * i] -= v * y0;
      y[3 * i + 1] -= v * y1;
      y[3 * i + 2] -= v * y2;
    }
  }
  for (std::size_t j = 0; j < m; ++j) {
    for (int a = 0; a < 3; ++a) y[3 * j + static_cast<std::size_t>(a)] *= f.inv_d[j];
  }
  for (std::size_t j = m; j-- > 0;) {
    double y0 = y[3 * j], y1 = y[3 * j + 1], y2 = y[3 * j + 2];
    for (int k = f.col_start[j]; k < f.col_start[j + 1]; ++k) {
      const auto i = static_cast<std::size_t>(f.row[static_cast<std::size_t>(k)]);
      const double v = f.val[static_cast<std::size_t>(k)];
      y0 -= v * y[3 * i];
      y1 -= v * y[3 * i + 1];
      y2 -= v * y[3 * i + 2];
    }
    y[3 * j] = y0;
    y[3 * j + 1] = y1;
    y[3 * j + 2] = y2;
  }
  for (std::size_t i = 0; i < m; ++i) {
    const auto pi = static_cast<std::size_t>(f.perm[i]);
    for (int a = 0; a < 3; ++a)
      x_(static_cast<Eigen::Index>(i), a) = y[3 * pi + static_cast<std::size_t>(a)];
  }
}

double StretchSolver::objective(const Eigen::MatrixX3d& filtered, const Eigen::MatrixX3d& targets,
                                const Eigen::MatrixX3d& p) const {
  const Eigen::MatrixX3d delta = L_ * filtered;
  double e = (L_ * p - delta).squaredNorm();
  for (std::size_t i = 0; i < current_.joints.size(); ++i) {
    e += current_.weights[i] *
         (targets.row(static_cast<Eigen::Index>(i)) - p.row(current_.joints[i])).squaredNorm();
  }
  return e;
}

Eigen::MatrixX3d dense_reference_solve(const Eigen::SparseMatrix<double>& laplacian,
                                       const Eigen::MatrixX3d& filtered, const ConstraintSet& set,
                                       const Eigen::MatrixX3d& targets, bool fix_root, int root) {
  const int n = static_cast<int>(laplacian.rows());
  const Eigen::MatrixXd L = Eigen::MatrixXd(laplacian);
  const Eigen::MatrixX3d delta = L * filtered;
  // Stack [L; √w e_lᵀ] p = [δ; √w q_l] and, with a fixed root, move its column to the right.
  const int rows = n + static_cast<int>(set.joints.size());
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(rows, n);
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(rows, 3);
  A.topRows(n) = L;
  b.topRows(n) = delta;
  for (std::size_t i = 0; i < set.joints.size(); ++i) {
    const double s = std::sqrt(set.weights[i]);
    const int r = n + static_cast<int>(i);
    A(r, set.joints[i]) = s;
    b.row(r) = s * targets.row(static_cast<Eigen::Index>(i));
  }
  Eigen::MatrixX3d out(n, 3);
  if (fix_root) {
    b -= A.col(root) * filtered.row(root);
    Eigen::MatrixXd Au(rows, n - 1);
    for (int j = 0, k = 0; j < n; ++j) {
      if (j != root) Au.col(k++) = A.col(j);
    }
    const Eigen::MatrixXd x = Au.colPivHouseholderQr().solve(b);
    for (int j = 0, k = 0; j < n; ++j) {
      if (j == root) {
        out.row(j) = filtered.row(j);
      } else {
        out.row(j) = x.row(k++);
      }
    }
  } else {
    out = A.colPivHouseholderQr().solve(b);
  }
  return out;
}

void temporal_smooth(std::vector<Eigen::MatrixX3d>& frames, int iterations) {
  if (frames.size() < 3 || iterations <= 0) return;
  std::vector<Eigen::MatrixX3d> prev(frames.size());
  for (int it = 0; it < iterations; ++it) {
    prev = frames;
    for (std::size_t t = 1; t + 1 < frames.size(); ++t) {
      frames[t] = 0.25 * prev[t - 1] + 0.5 * prev[t] + 0.25 * prev[t + 1];
    }
  }
}

}  // namespace toonstage::stretch
