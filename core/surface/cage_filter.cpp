#include "core/surface/cage_filter.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace toonstage::surface {

const char* to_string(CageFilterVariant v) {
  return v == CageFilterVariant::kPaper ? "paper" : "detail";
}

CageFilterVariant parse_cage_filter_variant(const std::string& name) {
  if (name == "paper") return CageFilterVariant::kPaper;
  if (name == "detail" || name == "detail-preserving") return CageFilterVariant::kDetailPreserving;
  throw std::invalid_argument("cage filter variant '" + name + "': expected 'paper' or 'detail'");
}

CageFit::CageFit(const CageWeights& W, const Eigen::MatrixXd& rest_cage, double regularisation)
    : W_(W), prev_(rest_cage) {
  if (W.cols() != rest_cage.rows() || rest_cage.cols() != 3) {
    throw std::invalid_argument("cage fit: W has " + std::to_string(W.cols()) +
                                " columns but the cage has " + std::to_string(rest_cage.rows()) +
                                " vertices");
  }
  if (!(regularisation >= 0 && regularisation <= 1)) {
    throw std::invalid_argument("cage fit: regularisation must be in [0, 1]");
  }
  W_.makeCompressed();
  Wt_ = W_.transpose();
  Eigen::MatrixXd A = Eigen::MatrixXd(Wt_ * W_);
  gram_ = A;
  const double mean_diag = A.diagonal().mean();
  lambda_ = regularisation * (mean_diag > 0 ? mean_diag : 1.0);
  A.diagonal().array() += lambda_;
  llt_.compute(A);
  if (llt_.info() != Eigen::Success) {
    throw std::invalid_argument(
        "cage fit: W^T W + lambda I is singular (a handle without any "
        "weight needs regularisation > 0)");
  }
  rhs_.resize(rest_cage.rows(), 3);
  gram_c_.resize(rest_cage.rows(), 3);
}

double CageFit::fit(const Eigen::MatrixXd& V, Eigen::MatrixXd& C) {
  if (V.rows() != W_.rows() || V.cols() != 3) {
    throw std::invalid_argument("cage fit: the frame has " + std::to_string(V.rows()) +
                                " vertices, the binding " + std::to_string(W_.rows()));
  }
  rhs_.noalias() = Wt_ * V;
  if (C.rows() != prev_.rows() || C.cols() != 3) C.resize(prev_.rows(), 3);
  // The first frame after a (re)start has no real previous frame: iterate the regularised solve
  // towards its fixed point (the least-squares fit) so the stream starts without a transient.
  const int iterations = warm_ ? 1 : 30;
  for (int k = 0; k < iterations; ++k) {
    C = rhs_;
    C += lambda_ * prev_;
    llt_.solveInPlace(C);
    prev_ = C;
  }
  warm_ = true;
  // |V - W C|^2 = |V|^2 - 2 <C, W^T V> + <C, W^T W C>: no second pass of W over the vertices.
  gram_c_.noalias() = gram_ * C;
  const double r2 = V.squaredNorm() - 2.0 * (C.array() * rhs_.array()).sum() +
                    (C.array() * gram_c_.array()).sum();
  return std::sqrt(std::max(r2, 0.0) / static_cast<double>(std::max<Eigen::Index>(V.rows(), 1)));
}

void CageFit::reset(const Eigen::MatrixXd& cage) {
  prev_ = cage;
  warm_ = false;
}

void rebuild(const CageWeights& W, const Eigen::MatrixXd& C, Eigen::MatrixXd& V) {
  if (V.rows() != W.rows() || V.cols() != 3) V.resize(W.rows(), 3);
  V.noalias() = W * C;
}

void cosine_interpolate(const Eigen::MatrixXd& c0, const Eigen::MatrixXd& c1, double alpha,
                        Eigen::MatrixXd& out) {
  const double c = std::cos(alpha), s = std::sin(alpha);
  out = (c * c) * c0 + (s * s) * c1;
}

CageFilter::CageFilter(const CageWeights& W, const Eigen::MatrixXd& rest_cage, double rate_hz,
                       const CageFilterParams& params)
    : fit_(W, rest_cage, params.regularisation),
      rest_(rest_cage),
      params_(params),
      filter_(3 * static_cast<int>(rest_cage.rows()), rate_hz, params.filter) {
  const auto m = rest_cage.rows();
  c_.resize(m, 3);
  c_filtered_.resize(m, 3);
  delta_.resize(m, 3);
  rebuilt_.resize(W.rows(), 3);
  in_.resize(static_cast<std::size_t>(3 * m));
  out_.resize(static_cast<std::size_t>(3 * m));
  ensure_history(filter_.lookahead_frames() + 1);
}

void CageFilter::ensure_history(int frames) {
  if (static_cast<int>(v_hist_.size()) >= frames) return;
  // Re-home the kept frames in the larger ring (frame t lives in slot t % size).
  const auto old_size = static_cast<std::int64_t>(v_hist_.size());
  std::vector<Eigen::MatrixXd> v(static_cast<std::size_t>(frames)),
      c(static_cast<std::size_t>(frames));
  for (std::int64_t t = std::max<std::int64_t>(0, pushed_ - old_size); t < pushed_; ++t) {
    v[static_cast<std::size_t>(t % frames)] =
        std::move(v_hist_[static_cast<std::size_t>(t % old_size)]);
    c[static_cast<std::size_t>(t % frames)] =
        std::move(c_hist_[static_cast<std::size_t>(t % old_size)]);
  }
  for (auto& M : v) {
    if (M.size() == 0) M.setZero(fit_.weights().rows(), 3);
  }
  for (auto& M : c) {
    if (M.size() == 0) M.setZero(rest_.rows(), 3);
  }
  v_hist_ = std::move(v);
  c_hist_ = std::move(c);
}

void CageFilter::emit(Eigen::MatrixXd& V_out) {
  const std::int64_t k = filter_.output_frame();
  for (Eigen::Index j = 0; j < c_filtered_.rows(); ++j) {
    for (int a = 0; a < 3; ++a) c_filtered_(j, a) = out_[static_cast<std::size_t>(3 * j + a)];
  }
  if (V_out.rows() != rebuilt_.rows() || V_out.cols() != 3) V_out.resize(rebuilt_.rows(), 3);
  if (params_.variant == CageFilterVariant::kPaper) {
    V_out.noalias() = fit_.weights() * c_filtered_;
    return;
  }
  const auto slot = static_cast<std::size_t>(k % static_cast<std::int64_t>(v_hist_.size()));
  delta_ = c_filtered_ - c_hist_[slot];
  V_out = v_hist_[slot];
  V_out.noalias() += fit_.weights() * delta_;
}

bool CageFilter::push(const Eigen::MatrixXd& V, Eigen::MatrixXd& V_out) {
  residual_ = fit_.fit(V, c_);
  const auto slot = static_cast<std::size_t>(pushed_ % static_cast<std::int64_t>(v_hist_.size()));
  v_hist_[slot] = V;  // same shape: a copy, no allocation
  c_hist_[slot] = c_;
  ++pushed_;
  for (Eigen::Index j = 0; j < c_.rows(); ++j) {
    for (int a = 0; a < 3; ++a) in_[static_cast<std::size_t>(3 * j + a)] = c_(j, a);
  }
  if (!filter_.push(in_, out_)) return false;
  emit(V_out);
  return true;
}

bool CageFilter::drain(Eigen::MatrixXd& V_out) {
  if (!filter_.drain(out_)) return false;
  emit(V_out);
  return true;
}

void CageFilter::set_params(const CageFilterParams& params) {
  filter_.set_params(params.filter);
  params_.filter = params.filter;
  params_.variant = params.variant;
  ensure_history(filter::lookahead_frames(params.filter, filter_.rate_hz()) + 1);
}

void CageFilter::reset() {
  filter_.reset();
  fit_.reset(rest_);
  pushed_ = 0;
}

}  // namespace toonstage::surface
