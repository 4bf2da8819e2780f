#include "core/surface/heat_weights.hpp"

#include <Eigen/Geometry>
#include <Eigen/SparseCholesky>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace toonstage::surface {

SkinWeights heat_weights(const TriMesh& mesh, const motion::Skeleton& skeleton,
                         const HeatWeightOptions& options) {
  if (!(options.heat > 0 && options.heat <= 100)) {
    throw std::invalid_argument("heat weights: heat must be in (0, 100]");
  }
  const int nv = mesh.vertex_count();
  const Eigen::MatrixX3d P = motion::rest_positions(skeleton);
  struct Bone {
    int joint;
    Eigen::Vector3d a, b;
  };
  std::vector<Bone> bones;
  for (const auto& [parent, child] : skeleton.bones()) {
    const Eigen::Vector3d a = P.row(parent).transpose(), b = P.row(child).transpose();
    if ((b - a).norm() > 1e-9) bones.push_back({parent, a, b});
  }
  if (bones.empty()) throw std::invalid_argument("heat weights: the skeleton has no bone");
  // Cotangent stiffness (positive semi-definite form K = -L) and lumped areas.
  std::vector<Eigen::Triplet<double>> kt;
  Eigen::VectorXd area = Eigen::VectorXd::Zero(nv);
  for (int f = 0; f < mesh.face_count(); ++f) {
    const int v[3] = {mesh.F(f, 0), mesh.F(f, 1), mesh.F(f, 2)};
    const Eigen::Vector3d x[3] = {mesh.V.row(v[0]).transpose(), mesh.V.row(v[1]).transpose(),
                                  mesh.V.row(v[2]).transpose()};
    const double a2 = (x[1] - x[0]).cross(x[2] - x[0]).norm();
    if (a2 <= 0) continue;
    for (int k = 0; k < 3; ++k) area(v[k]) += a2 / 6.0;
    for (int k = 0; k < 3; ++k) {
      // cot of the angle at corner k weighs the opposite edge (i, j).
      const int i = (k + 1) % 3, j = (k + 2) % 3;
      const Eigen::Vector3d e1 = x[i] - x[k], e2 = x[j] - x[k];
      const double cot = e1.dot(e2) / e1.cross(e2).norm();
      const double w = 0.5 * std::clamp(cot, -1e3, 1e3);
      kt.emplace_back(v[i], v[j], -w);
      kt.emplace_back(v[j], v[i], -w);
      kt.emplace_back(v[i], v[i], w);
      kt.emplace_back(v[j], v[j], w);
    }
  }
  // Nearest bone per vertex (ties within 1% share), and H.
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(nv, static_cast<Eigen::Index>(bones.size()));
  Eigen::VectorXd h(nv);
  std::vector<double> d(bones.size());
  for (int i = 0; i < nv; ++i) {
    const Eigen::Vector3d p = mesh.V.row(i).transpose();
    double best = 1e300;
    for (std::size_t b = 0; b < bones.size(); ++b) {
      const Eigen::Vector3d ab = bones[b].b - bones[b].a;
      const double t = std::clamp((p - bones[b].a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      d[b] = (p - (bones[b].a + t * ab)).norm();
      best = std::min(best, d[b]);
    }
    best = std::max(best, 1e-6);
    h(i) = options.heat / (best * best);
    if (area(i) <= 0) {
      // On no face (an unused vertex, degenerate faces only): no diffusion reaches it, so it
      // follows its nearest bone rigidly instead of making the system singular.
      area(i) = 1.0 / h(i);
    }
    int ties = 0;
    for (std::size_t b = 0; b < bones.size(); ++b) ties += d[b] <= best * 1.01 ? 1 : 0;
    for (std::size_t b = 0; b < bones.size(); ++b) {
      if (d[b] <= best * 1.01) rhs(i, static_cast<Eigen::Index>(b)) = area(i) * h(i) / ties;
    }
  }
  Eigen::SparseMatrix<double> A(nv, nv);
  A.setFromTriplets(kt.begin(), kt.end());
  for (int i = 0; i < nv; ++i) A.coeffRef(i, i) += area(i) * h(i);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
  if (solver.info() != Eigen::Success) {
    throw std::invalid_argument("heat weights: singular system (isolated vertices?)");
  }
  const Eigen::MatrixXd Wb = solver.solve(rhs);
  // Bones to joints.
  std::vector<Eigen::Triplet<double>> t;
  for (int i = 0; i < nv; ++i) {
    for (std::size_t b = 0; b < bones.size(); ++b) {
      const double w = std::clamp(Wb(i, static_cast<Eigen::Index>(b)), 0.0, 1.0);
      if (w > 1e-6) t.emplace_back(i, bones[b].joint, w);
    }
  }
  SkinWeights W(nv, skeleton.size());
  W.setFromTriplets(t.begin(), t.end());  // duplicates (several bones of one joint) add up
  return prune_weights(W, options.max_influences, options.min_weight);
}

}  // namespace toonstage::surface
