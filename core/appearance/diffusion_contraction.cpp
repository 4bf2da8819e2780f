#include "core/appearance/diffusion_contraction.hpp"

#include <string>

#include "core/common/error.hpp"
#include "core/surface/mesh.hpp"

namespace toonstage::appearance {

DiffusionContraction::DiffusionContraction(const Eigen::MatrixXi& F, int vertex_count) {
  if (vertex_count < 0) throw Error("diffusion-contraction: negative vertex count");
  if (F.size() > 0 && (F.cols() != 3 || F.minCoeff() < 0 || F.maxCoeff() >= vertex_count))
    throw Error("diffusion-contraction: F must be #F by 3 with indices in 0.." +
                std::to_string(vertex_count - 1));
  const auto adj = surface::vertex_adjacency(F, vertex_count);
  offsets_.assign(static_cast<std::size_t>(vertex_count) + 1, 0);
  for (int i = 0; i < vertex_count; ++i)
    offsets_[i + 1] = offsets_[i] + static_cast<int>(adj[static_cast<std::size_t>(i)].size());
  neighbours_.reserve(static_cast<std::size_t>(offsets_.back()));
  for (const auto& row : adj) neighbours_.insert(neighbours_.end(), row.begin(), row.end());
}

Eigen::MatrixXf DiffusionContraction::apply(const Eigen::MatrixXf& rho,
                                            const DiffusionContractionParams& params,
                                            const Eigen::VectorXi* seen) const {
  const int n = vertex_count();
  if (rho.rows() != n || rho.cols() != 3)
    throw Error("diffusion-contraction: rho must be #V by 3 (#V = " + std::to_string(n) + ")");
  if (seen && seen->size() != n) throw Error("diffusion-contraction: seen must have #V entries");
  const double mu_c = params.contraction_mu < 0 ? params.mu : params.contraction_mu;
  if (!(params.mu >= 0 && params.mu <= 1))
    throw Error("diffusion-contraction: mu must be in [0, 1]");
  if (!(mu_c >= 0 && mu_c <= params.mu))
    throw Error("diffusion-contraction: contraction_mu must be in [0, mu]");
  if (params.iterations < 0 || params.iterations > 1000)
    throw Error("diffusion-contraction: iterations must be in [0, 1000]");

  Eigen::MatrixXf x = rho;
  if (seen) {
    // Breadth-first fill of unseen vertices from already-known neighbours, one ring at a time.
    // `queued` keeps each vertex in a frontier once: without it a vertex is pushed by every
    // filled neighbour and the frontier grows geometrically over a large unseen region.
    std::vector<char> known(static_cast<std::size_t>(n)), queued(static_cast<std::size_t>(n));
    std::vector<int> frontier, next;
    for (int i = 0; i < n; ++i) known[i] = (*seen)(i) > 0;
    for (int i = 0; i < n; ++i)
      if (!known[i])
        for (int k = offsets_[i]; k < offsets_[i + 1]; ++k)
          if (known[neighbours_[k]]) {
            frontier.push_back(i);
            queued[i] = 1;
            break;
          }
    std::vector<std::pair<int, Eigen::RowVector3f>> fills;
    while (!frontier.empty()) {
      next.clear();
      fills.clear();
      for (int i : frontier) {
        Eigen::RowVector3f s = Eigen::RowVector3f::Zero();
        int m = 0;
        for (int k = offsets_[i]; k < offsets_[i + 1]; ++k)
          if (known[neighbours_[k]]) s += x.row(neighbours_[k]), ++m;
        if (m > 0) fills.emplace_back(i, s / static_cast<float>(m));
      }
      for (const auto& [i, c] : fills) {
        x.row(i) = c;
        known[i] = 1;
      }
      for (const auto& [i, c] : fills)
        for (int k = offsets_[i]; k < offsets_[i + 1]; ++k) {
          const int j = neighbours_[k];
          if (!known[j] && !queued[j]) {
            queued[j] = 1;
            next.push_back(j);
          }
        }
      frontier.swap(next);
    }
  }

  // L = U / 2 (see the header): its spectrum lies in [-1, 0], so no allowed mu amplifies.
  Eigen::MatrixXf lap(n, 3);
  auto umbrella = [&](const Eigen::MatrixXf& v) {
    for (int i = 0; i < n; ++i) {
      const int b = offsets_[i], e = offsets_[i + 1];
      if (b == e) {
        lap.row(i).setZero();
        continue;
      }
      Eigen::RowVector3f s = Eigen::RowVector3f::Zero();
      for (int k = b; k < e; ++k) s += v.row(neighbours_[k]);
      lap.row(i) = 0.5f * (s / static_cast<float>(e - b) - v.row(i));
    }
  };
  for (int it = 0; it < params.iterations; ++it) {
    umbrella(x);
    x += static_cast<float>(params.mu) * lap;  // diffusion
    umbrella(x);
    x -= static_cast<float>(mu_c) * lap;  // contraction
  }
  return x.cwiseMax(0.0f).cwiseMin(1.0f);
}

}  // namespace toonstage::appearance
