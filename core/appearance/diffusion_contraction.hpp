#pragma once
// Diffusion-contraction of per-vertex colours (paper §4.2): alternating smoothing and sharpening
// passes over the mesh's one-ring that remove ghosting and noisy texels while keeping the
// overall intensity ("global seamless intensity").
//
// The paper writes both passes as rho <- (1 - mu) rho + mu * mean_j (rho_j - rho_i) (and the
// sign-flipped difference). Read literally the first would decay every colour towards black; we
// read it, as the surrounding text describes, as a smoothing step and a sharpening step of the
// umbrella operator U(rho)_i = mean_{j in N(i)} rho_j - rho_i, normalised to L = U / 2:
//   diffusion:   rho <- rho + mu   * L(rho)     (= (1 - mu/2) rho + mu/2 * mean_j rho_j)
//   contraction: rho <- rho - mu_c * L(rho)     (sharpening, the sign-flipped difference)
// Why U / 2: U = D^-1 A - I is similar to the symmetric D^-1/2 A D^-1/2 - I, so its eigenvalues
// are real, and by Gershgorin (diagonal -1, off-diagonal row sum 1) they lie in [-2, 0] on any
// mesh (about -1.5 on the test meshes). One iteration multiplies the eigenvector of L's
// eigenvalue -x (x in [0, 1]) by g(x) = (1 - mu x)(1 + mu_c x). With 0 <= mu_c <= mu <= 1,
// g(0) = 1 (constant colour kept exactly), g is non-increasing and g(1) = (1 - mu)(1 + mu_c)
// >= 0: every allowed (mu, mu_c) damps every frequency and the highest ones at least as much as
// the middle ones. The unnormalised U gave g = 1 - mu^2 x'^2 with x' up to 2: the highest
// frequencies grew for mu > 0.71 (0.94 at the test meshes' -1.5) and were damped less than middle
// ones above mu = 0.5 (0.67). Vertices that were never seen are filled first from their coloured
// neighbours (breadth first), so holes take the colour around them.
#include <Eigen/Core>

#include <vector>

namespace toonstage::appearance {

struct DiffusionContractionParams {
  double mu = 0.5;             // damping, [0, 1]
  double contraction_mu = -1;  // sharpening step, [0, mu] (more would amplify); < 0 means "= mu"
  int iterations = 3;          // diffusion + contraction pairs, [0, 1000]
};

class DiffusionContraction {
 public:
  // Builds the one-ring graph of F (#F by 3) over vertex_count vertices once.
  DiffusionContraction(const Eigen::MatrixXi& F, int vertex_count);

  // rho: #V by 3. `seen` (optional, #V): per-vertex frame counts; 0 = unknown colour, filled
  // from neighbours before smoothing. Results are clamped to [0, 1] (the filter itself never
  // leaves the input's range by more than its damped noise). Throws toonstage::Error on
  // parameters out of range (mu outside [0, 1], contraction_mu above mu) or mismatched sizes.
  Eigen::MatrixXf apply(const Eigen::MatrixXf& rho, const DiffusionContractionParams& params,
                        const Eigen::VectorXi* seen = nullptr) const;

  int vertex_count() const { return static_cast<int>(offsets_.size()) - 1; }

 private:
  std::vector<int> offsets_;  // CSR: neighbours of i are neighbours_[offsets_[i]..offsets_[i+1])
  std::vector<int> neighbours_;
};

}  // namespace toonstage::appearance
