#include "core/surface/cage_weights.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

namespace toonstage::surface {

CageWeights reduce_weights(const Eigen::MatrixXd& W, int k, double threshold) {
  const Eigen::Index m = W.cols();
  const Eigen::Index keep = k <= 0 ? m : std::min<Eigen::Index>(k, m);
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<std::size_t>(W.rows() * keep));
  std::vector<int> order(static_cast<std::size_t>(m));
  for (Eigen::Index i = 0; i < W.rows(); ++i) {
    std::iota(order.begin(), order.end(), 0);
    std::partial_sort(order.begin(), order.begin() + keep, order.end(),
                      [&](int a, int b) { return std::abs(W(i, a)) > std::abs(W(i, b)); });
    double sum = 0;
    Eigen::Index n = 0;
    for (; n < keep; ++n) {
      const double w = W(i, order[static_cast<std::size_t>(n)]);
      if (n > 0 && (std::abs(w) < threshold || w == 0)) break;
      sum += w;
    }
    for (Eigen::Index j = 0; j < n; ++j) {
      const int c = order[static_cast<std::size_t>(j)];
      t.emplace_back(static_cast<int>(i), c, sum != 0 ? W(i, c) / sum : W(i, c));
    }
  }
  CageWeights S(W.rows(), W.cols());
  S.setFromTriplets(t.begin(), t.end());
  S.makeCompressed();
  return S;
}

namespace {
template <typename M>
CoordinateErrors errors(const M& W, const TriMesh& cage, const Eigen::MatrixXd& points,
                        double nonzeros) {
  CoordinateErrors e;
  const Eigen::VectorXd sums = W * Eigen::VectorXd::Ones(W.cols());
  e.partition_of_unity = (sums.array() - 1.0).abs().maxCoeff();
  const Eigen::MatrixXd rebuilt = W * cage.V;
  e.linear_precision = (rebuilt - points).rowwise().norm().maxCoeff();
  e.mean_nonzeros = nonzeros / static_cast<double>(std::max<Eigen::Index>(W.rows(), 1));
  return e;
}
}  // namespace

CoordinateErrors coordinate_errors(const Eigen::MatrixXd& W, const TriMesh& cage,
                                   const Eigen::MatrixXd& points) {
  CoordinateErrors e = errors(W, cage, points, static_cast<double>((W.array() != 0).count()));
  e.min_weight = std::min(0.0, W.minCoeff());
  return e;
}

CoordinateErrors coordinate_errors(const CageWeights& W, const TriMesh& cage,
                                   const Eigen::MatrixXd& points) {
  CoordinateErrors e = errors(W, cage, points, static_cast<double>(W.nonZeros()));
  double mn = 0;
  for (int k = 0; k < W.outerSize(); ++k) {
    for (CageWeights::InnerIterator it(W, k); it; ++it) mn = std::min(mn, it.value());
  }
  e.min_weight = mn;
  return e;
}

}  // namespace toonstage::surface
