#include "core/surface/mesh.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace toonstage::surface {

Eigen::MatrixXd vertex_normals(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  Eigen::MatrixXd N = Eigen::MatrixXd::Zero(V.rows(), 3);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0));
    const Eigen::Vector3d b = V.row(F(f, 1));
    const Eigen::Vector3d c = V.row(F(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);  // length = 2 * area: area weighting
    for (int k = 0; k < 3; ++k) N.row(F(f, k)) += n.transpose();
  }
  for (Eigen::Index i = 0; i < N.rows(); ++i) {
    const double len = N.row(i).norm();
    if (len > 0) N.row(i) /= len;
  }
  return N;
}

std::vector<std::vector<int>> vertex_adjacency(const Eigen::MatrixXi& F, int vertex_count) {
  std::vector<std::vector<int>> adj(static_cast<std::size_t>(vertex_count));
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k);
      const int b = F(f, (k + 1) % 3);
      adj[static_cast<std::size_t>(a)].push_back(b);
      adj[static_cast<std::size_t>(b)].push_back(a);
    }
  }
  for (auto& row : adj) {
    std::sort(row.begin(), row.end());
    row.erase(std::unique(row.begin(), row.end()), row.end());
  }
  return adj;
}

Closure closure(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F) {
  if (F.rows() == 0 || F.cols() != 3) return Closure::kOpen;
  // Directed edges u -> v as 64-bit keys: closed and oriented when each occurs once and so does
  // its reverse.
  std::vector<std::uint64_t> directed;
  directed.reserve(static_cast<std::size_t>(F.rows()) * 3);
  auto key = [](int u, int v) {
    return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(u)) << 32) |
           static_cast<std::uint32_t>(v);
  };
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int u = F(f, k), v = F(f, (k + 1) % 3);
      if (u < 0 || v < 0 || u >= V.rows() || v >= V.rows()) return Closure::kOpen;
      if (u != v) directed.push_back(key(u, v));  // a collapsed edge bounds nothing
    }
  std::sort(directed.begin(), directed.end());
  if (std::adjacent_find(directed.begin(), directed.end()) != directed.end()) return Closure::kOpen;
  for (const std::uint64_t e : directed) {
    const auto reverse = key(static_cast<int>(e & 0xffffffffu), static_cast<int>(e >> 32));
    if (!std::binary_search(directed.begin(), directed.end(), reverse)) return Closure::kOpen;
  }
  double volume6 = 0;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    volume6 += a.dot(b.cross(c));
  }
  if (!(std::abs(volume6) > 0) || !std::isfinite(volume6)) return Closure::kOpen;
  return volume6 > 0 ? Closure::kOutward : Closure::kInward;
}

Eigen::Matrix<double, 2, 3> bounds(const Eigen::MatrixXd& V) {
  Eigen::Matrix<double, 2, 3> b;
  if (V.rows() == 0) {
    b.setZero();
    return b;
  }
  b.row(0) = V.colwise().minCoeff();
  b.row(1) = V.colwise().maxCoeff();
  return b;
}

}  // namespace toonstage::surface
