#include "core/surface/mean_value_coordinates.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace toonstage::surface {

void mean_value_coordinates(const TriMesh& cage, const Eigen::Vector3d& p,
                            Eigen::Ref<Eigen::VectorXd> w, Eigen::MatrixX3d& u,
                            Eigen::VectorXd& d) {
  const Eigen::Index n = cage.V.rows();
  if (w.size() != n) throw std::invalid_argument("mean_value_coordinates: w has the wrong size");
  u.resize(n, 3);
  d.resize(n);
  w.setZero();
  // Relative to the cage's size, so the tolerances do not depend on units.
  constexpr double kEps = 1e-12;
  for (Eigen::Index j = 0; j < n; ++j) {
    const Eigen::Vector3d r = cage.V.row(j).transpose() - p;
    d(j) = r.norm();
    if (d(j) < kEps) {  // at a cage vertex
      w(j) = 1.0;
      return;
    }
    u.row(j) = (r / d(j)).transpose();
  }
  for (Eigen::Index f = 0; f < cage.F.rows(); ++f) {
    const int v[3] = {cage.F(f, 0), cage.F(f, 1), cage.F(f, 2)};
    double theta[3], l[3];
    for (int i = 0; i < 3; ++i) {
      l[i] = (u.row(v[(i + 1) % 3]) - u.row(v[(i + 2) % 3])).norm();
      theta[i] = 2.0 * std::asin(std::min(1.0, l[i] / 2.0));
    }
    const double h = 0.5 * (theta[0] + theta[1] + theta[2]);
    if (std::numbers::pi - h < 1e-10) {
      // p lies on this face: 2D barycentric coordinates.
      w.setZero();
      double sum = 0;
      for (int i = 0; i < 3; ++i) {
        const double wi = std::sin(theta[i]) * d(v[(i + 2) % 3]) * d(v[(i + 1) % 3]);
        w(v[i]) += wi;
        sum += wi;
      }
      w /= sum;
      return;
    }
    double c[3], s[3];
    const Eigen::Vector3d u0 = u.row(v[0]).transpose(), u1 = u.row(v[1]).transpose(),
                          u2 = u.row(v[2]).transpose();
    const double sign = u0.dot(u1.cross(u2)) < 0 ? -1.0 : 1.0;  // det[u0 u1 u2]
    bool coplanar = false;
    for (int i = 0; i < 3; ++i) {
      c[i] = 2.0 * std::sin(h) * std::sin(h - theta[i]) /
                 (std::sin(theta[(i + 1) % 3]) * std::sin(theta[(i + 2) % 3])) -
             1.0;
      s[i] = sign * std::sqrt(std::max(0.0, 1.0 - c[i] * c[i]));
      if (std::abs(s[i]) <= 1e-10) coplanar = true;
    }
    if (coplanar) continue;  // p in the face's plane but outside it: no contribution
    for (int i = 0; i < 3; ++i) {
      const int ip = (i + 1) % 3, im = (i + 2) % 3;
      w(v[i]) += (theta[i] - c[ip] * theta[im] - c[im] * theta[ip]) /
                 (d(v[i]) * std::sin(theta[ip]) * s[im]);
    }
  }
  const double sum = w.sum();
  if (sum != 0) w /= sum;
}

Eigen::MatrixXd mean_value_coordinates(const TriMesh& cage, const Eigen::MatrixXd& points) {
  Eigen::MatrixXd W(points.rows(), cage.V.rows());
  Eigen::MatrixX3d u;
  Eigen::VectorXd d, w(cage.V.rows());
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    mean_value_coordinates(cage, points.row(i).transpose(), w, u, d);
    W.row(i) = w.transpose();
  }
  return W;
}

}  // namespace toonstage::surface
