#pragma once
// Diffusion-contraction of per-vertex colours (paper §4.2): alternating smoothing and sharpening
// passes over the mesh's one-ring that remove ghosting and noisy texels while keeping the
// overall intensity ("global seamless intensity").
//
// The paper writes both passes as rho <- (1 - mu) rho + mu * mean_j (rho_j - rho_i) (and the
// sign-flipped difference). Read literally the first would decay every colour towards black; we
// read it, as the surrounding text describes, as the umbrella operator L(rho)_i =
// mean_{j in N(i)} rho_j - rho_i applied as
//   diffusion:   rho <- rho + mu   * L(rho)     (= (1 - mu) rho + mu * mean_j rho_j)
//   contraction: rho <- rho - mu_c * L(rho)     (sharpening, the sign-flipped difference)
// With mu_c = mu one iteration is (I + mu L)(I - mu L) = I - mu^2 L^2: constant colour is
// preserved exactly and the highest-frequency noise is damped most (Taubin-style, no contrast
// loss of large regions). Vertices that were never seen are filled first from their coloured
// neighbours (breadth first), so holes take the colour around them.
#include <Eigen/Core>

#include <vector>

namespace toonstage::appearance {

struct DiffusionContractionParams {
  double mu = 0.5;             // damping, [0, 1]
  double contraction_mu = -1;  // sharpening step, [0, 1]; < 0 means "= mu"
  int iterations = 3;          // diffusion + contraction pairs, [0, 1000]
};

class DiffusionContraction {
 public:
  // Builds the one-ring graph of F (#F by 3) over vertex_count vertices once.
  DiffusionContraction(const Eigen::MatrixXi& F, int vertex_count);

  // rho: #V by 3. `seen` (optional, #V): per-vertex frame counts; 0 = unknown colour, filled
  // from neighbours before smoothing. Results are clamped to [0, 1]. Throws toonstage::Error on
  // parameters out of range or mismatched sizes.
  Eigen::MatrixXf apply(const Eigen::MatrixXf& rho, const DiffusionContractionParams& params,
                        const Eigen::VectorXi* seen = nullptr) const;

  int vertex_count() const { return static_cast<int>(offsets_.size()) - 1; }

 private:
  std::vector<int> offsets_;  // CSR: neighbours of i are neighbours_[offsets_[i]..offsets_[i+1])
  std::vector<int> neighbours_;
};

}  // namespace toonstage::appearance
