// Diffusion-contraction damps colour noise for every allowed mu (issue 17 item 5): measured on the
// eigenvectors of the sphere's umbrella operator (each one is a pure frequency) and on per-vertex
// noise, against the spectrum computed here independently of the filter.
#include "core/appearance/diffusion_contraction.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <random>
#include <set>
#include <utility>
#include <vector>

#include "core/common/error.hpp"
#include "tests/render/test_meshes.hpp"

namespace ta = toonstage::appearance;

namespace {

// The umbrella operator U = D^-1 A - I of the mesh's edge graph, through its symmetric twin
// S = D^-1/2 A D^-1/2 - I (same eigenvalues; U's eigenvectors are D^-1/2 times S's).
struct Spectrum {
  Eigen::VectorXd lambda;  // ascending: most negative (highest frequency) first
  Eigen::MatrixXd u;       // S's orthonormal eigenvectors, columns
  Eigen::VectorXd sqrt_degree;
  // The k-th eigenvector of U (a pure frequency on the mesh).
  Eigen::VectorXd mode(int k) const { return u.col(k).cwiseQuotient(sqrt_degree); }
  // Coefficients of x in U's eigenbasis (D-orthonormal).
  Eigen::VectorXd coefficients(const Eigen::VectorXd& x) const {
    return u.transpose() * x.cwiseProduct(sqrt_degree);
  }
};

Spectrum umbrella_spectrum(const Eigen::MatrixXi& F, int n) {
  std::set<std::pair<int, int>> edges;
  for (int f = 0; f < F.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = F(f, c), b = F(f, (c + 1) % 3);
      edges.insert({std::min(a, b), std::max(a, b)});
    }
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n, n);
  for (const auto& [a, b] : edges) A(a, b) = A(b, a) = 1;
  Spectrum s;
  s.sqrt_degree = A.rowwise().sum().cwiseSqrt();
  const Eigen::VectorXd inv = s.sqrt_degree.cwiseInverse();
  const Eigen::MatrixXd S =
      inv.asDiagonal() * A * inv.asDiagonal() - Eigen::MatrixXd::Identity(n, n);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
  s.lambda = es.eigenvalues();
  s.u = es.eigenvectors();
  return s;
}

// One colour channel `x` around mid-grey through the filter (all three channels alike), small
// enough that the [0, 1] clamp never acts: the result is the filter's own.
Eigen::VectorXd filtered(const ta::DiffusionContraction& dc, const Eigen::VectorXd& x,
                         const ta::DiffusionContractionParams& p) {
  Eigen::MatrixXf rho(x.size(), 3);
  for (int c = 0; c < 3; ++c) rho.col(c) = (0.5 + x.array()).cast<float>().matrix();
  const Eigen::MatrixXf out = dc.apply(rho, p);
  EXPECT_LT((out.col(0) - out.col(2)).cwiseAbs().maxCoeff(), 1e-6f);
  return out.col(0).cast<double>().array() - 0.5;
}

class DiffusionContractionSphere : public ::testing::Test {
 protected:
  DiffusionContractionSphere()
      : mesh_(toonstage::test::uv_sphere(1.0, {0, 0, 0}, 14, 28, false)),
        dc_(mesh_.F, mesh_.vertex_count()),
        spectrum_(umbrella_spectrum(mesh_.F, mesh_.vertex_count())) {}
  toonstage::surface::TriMesh mesh_;
  ta::DiffusionContraction dc_;
  Spectrum spectrum_;
};

// The allowed range, sampled finely at its top end where the unnormalised operator failed.
std::vector<double> allowed_mus() {
  std::vector<double> mus;
  for (int k = 1; k <= 20; ++k) mus.push_back(0.05 * k);
  mus.push_back(0.67);
  mus.push_back(0.94);
  mus.push_back(0.97);
  return mus;
}

TEST_F(DiffusionContractionSphere, TheSpectrumReachesWhereTheUnnormalisedFilterAmplified) {
  // Gershgorin's bound holds, and the sphere reaches far enough down that I - mu^2 U^2 (the
  // former formulation) had a gain above 1 inside [0, 1]: this test can tell the two apart.
  EXPECT_GE(spectrum_.lambda(0), -2.0 - 1e-9);
  EXPECT_LE(spectrum_.lambda(spectrum_.lambda.size() - 1), 1e-9);
  EXPECT_LT(spectrum_.lambda(0), -1.45);
  EXPECT_GT(std::abs(1 - spectrum_.lambda(0) * spectrum_.lambda(0)), 1.0);  // former gain, mu 1
}

TEST_F(DiffusionContractionSphere, EveryAllowedMuDampsHighFrequenciesMonotonically) {
  const int n = mesh_.vertex_count();
  // Eigenvectors from the highest frequency (k = 0) to the lowest non-constant one (n - 2).
  const std::vector<int> modes = {0, 1, n / 20, n / 8, n / 4, n / 2, 3 * n / 4, n - 10, n - 2};
  for (const double mu : allowed_mus()) {
    ta::DiffusionContractionParams p;
    p.mu = mu;
    p.iterations = 1;
    double previous_gain = 0.0;
    for (const int k : modes) {
      const Eigen::VectorXd x = 0.1 * spectrum_.mode(k) / spectrum_.mode(k).cwiseAbs().maxCoeff();
      const Eigen::VectorXd y = filtered(dc_, x, p);
      const double gain = y.dot(x) / x.dot(x);  // an eigenvector: y = g x
      EXPECT_LT((y - gain * x).norm(), 1e-4 * x.norm()) << "mu " << mu << " mode " << k;
      // The model of the header: g = (1 - mu x)(1 + mu x) with x = -lambda / 2.
      const double xi = -spectrum_.lambda(k) / 2;
      EXPECT_NEAR(gain, (1 - mu * xi) * (1 + mu * xi), 1e-4) << "mu " << mu << " mode " << k;
      EXPECT_GE(gain, -1e-5) << "mu " << mu << " mode " << k;
      EXPECT_LE(gain, 1.0 + 1e-5) << "mu " << mu << " mode " << k;
      // Lower frequencies (larger k) are damped no more than higher ones.
      EXPECT_GE(gain, previous_gain - 1e-5) << "mu " << mu << " mode " << k;
      previous_gain = gain;
    }
  }
}

TEST_F(DiffusionContractionSphere, PerVertexNoiseEnergyDecreasesForEveryAllowedMu) {
  const int n = mesh_.vertex_count();
  std::mt19937 rng(17);
  std::normal_distribution<double> noise(0.0, 0.04);  // 12 sigma to the clamp
  Eigen::VectorXd x(n);
  for (int i = 0; i < n; ++i) x(i) = noise(rng);
  const Eigen::VectorXd c0 = spectrum_.coefficients(x);
  // Bands by frequency: the highest third of the spectrum and the middle third (index 0 is the
  // highest frequency; the constant mode, last, is left out).
  auto band_energy = [&](const Eigen::VectorXd& c, int from, int to) {
    return c.segment(from, to - from).squaredNorm();
  };
  const int third = (n - 1) / 3;
  for (const double mu : allowed_mus()) {
    for (const int iterations : {1, 4}) {
      ta::DiffusionContractionParams p;
      p.mu = mu;
      p.iterations = iterations;
      const Eigen::VectorXd c = spectrum_.coefficients(filtered(dc_, x, p));
      const double total0 = c0.head(n - 1).squaredNorm(), total = c.head(n - 1).squaredNorm();
      EXPECT_LT(total, total0) << "mu " << mu;
      EXPECT_NEAR(c(n - 1), c0(n - 1), 1e-4 * std::abs(c0(n - 1)) + 1e-6);  // the mean is kept
      const double high = band_energy(c, 0, third) / band_energy(c0, 0, third);
      const double middle = band_energy(c, third, 2 * third) / band_energy(c0, third, 2 * third);
      EXPECT_LE(high, middle + 1e-6) << "mu " << mu << " iterations " << iterations;
      EXPECT_LT(middle, 1.0) << "mu " << mu;
    }
  }
}

TEST_F(DiffusionContractionSphere, AContractionStrongerThanTheDiffusionIsRefused) {
  // Its g(x) = (1 - mu x)(1 + mu_c x) exceeds 1 at low frequencies when mu_c > mu.
  Eigen::MatrixXf rho = Eigen::MatrixXf::Constant(mesh_.vertex_count(), 3, 0.5f);
  ta::DiffusionContractionParams p;
  p.mu = 0.4;
  p.contraction_mu = 0.5;
  EXPECT_THROW(dc_.apply(rho, p), toonstage::Error);
  p.contraction_mu = 0.4;
  EXPECT_NO_THROW(dc_.apply(rho, p));
  p.contraction_mu = 0.0;  // pure diffusion: allowed, damps too
  EXPECT_NO_THROW(dc_.apply(rho, p));
  p.mu = 1.01;
  p.contraction_mu = -1;
  EXPECT_THROW(dc_.apply(rho, p), toonstage::Error);
}

}  // namespace
