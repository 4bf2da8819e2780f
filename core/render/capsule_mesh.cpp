#include "core/render/capsule_mesh.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <vector>

#include "core/common/error.hpp"

namespace toonstage::render {

namespace {

struct Builder {
  std::vector<Eigen::Vector3d> v, n;
  std::vector<Eigen::Vector3i> f;
  int add(const Eigen::Vector3d& p, const Eigen::Vector3d& normal) {
    v.push_back(p);
    n.push_back(normal);
    return static_cast<int>(v.size()) - 1;
  }
};

// Two unit vectors orthogonal to d (and to each other).
void frame_of(const Eigen::Vector3d& d, Eigen::Vector3d& u, Eigen::Vector3d& w) {
  const Eigen::Vector3d a =
      std::abs(d.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  u = d.cross(a).normalized();
  w = d.cross(u);
}

void ball(Builder& b, const Eigen::Vector3d& c, double r, int sides) {
  const int rings = std::max(3, sides / 2 + 1);
  const int base = static_cast<int>(b.v.size());
  b.add(c + Eigen::Vector3d(0, r, 0), Eigen::Vector3d::UnitY());
  for (int i = 1; i < rings; ++i) {
    const double th = std::numbers::pi * i / rings;
    for (int s = 0; s < sides; ++s) {
      const double ph = 2 * std::numbers::pi * s / sides;
      const Eigen::Vector3d nn(std::sin(th) * std::cos(ph), std::cos(th),
                               -std::sin(th) * std::sin(ph));
      b.add(c + r * nn, nn);
    }
  }
  const int bottom = b.add(c - Eigen::Vector3d(0, r, 0), -Eigen::Vector3d::UnitY());
  auto ring = [&](int i, int s) { return base + 1 + (i - 1) * sides + (s % sides); };
  for (int s = 0; s < sides; ++s) b.f.emplace_back(base, ring(1, s), ring(1, s + 1));
  for (int i = 1; i < rings - 1; ++i)
    for (int s = 0; s < sides; ++s) {
      b.f.emplace_back(ring(i, s), ring(i + 1, s), ring(i + 1, s + 1));
      b.f.emplace_back(ring(i, s), ring(i + 1, s + 1), ring(i, s + 1));
    }
  for (int s = 0; s < sides; ++s)
    b.f.emplace_back(bottom, ring(rings - 1, s + 1), ring(rings - 1, s));
}

void cylinder(Builder& b, const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, double r,
              int sides) {
  const Eigen::Vector3d d = (p1 - p0).normalized();
  Eigen::Vector3d u, w;
  frame_of(d, u, w);
  const int base = static_cast<int>(b.v.size());
  for (int s = 0; s < sides; ++s) {
    const double ph = 2 * std::numbers::pi * s / sides;
    const Eigen::Vector3d nn = std::cos(ph) * u + std::sin(ph) * w;
    b.add(p0 + r * nn, nn);
    b.add(p1 + r * nn, nn);
  }
  // Caps (inside the balls, but they keep every piece closed for the renderer's culling).
  const int c0 = b.add(p0, -d), c1 = b.add(p1, d);
  for (int s = 0; s < sides; ++s) {
    const int a0 = base + 2 * s, a1 = a0 + 1;
    const int b0 = base + 2 * ((s + 1) % sides), b1 = b0 + 1;
    // Counter-clockwise seen from outside: u, w, d is right-handed.
    b.f.emplace_back(a0, b0, b1);
    b.f.emplace_back(a0, b1, a1);
    b.f.emplace_back(c0, b0, a0);
    b.f.emplace_back(c1, a1, b1);
  }
}

}  // namespace

surface::TriMesh capsule_mesh(const Eigen::MatrixX3d& points,
                              std::span<const std::pair<int, int>> segments,
                              const CapsuleStyle& style) {
  if (!(style.radius > 0)) throw Error("capsule mesh: radius must be positive");
  const int sides = std::max(3, style.sides);
  const auto np = static_cast<int>(points.rows());
  std::vector<char> used(static_cast<std::size_t>(np), 0);
  Builder b;
  for (const auto& [i, j] : segments) {
    if (i < 0 || j < 0 || i >= np || j >= np)
      throw Error("capsule mesh: segment index out of range 0.." + std::to_string(np - 1));
    used[static_cast<std::size_t>(i)] = used[static_cast<std::size_t>(j)] = 1;
    const Eigen::Vector3d p0 = points.row(i), p1 = points.row(j);
    if ((p1 - p0).norm() > 1e-9 * std::max(1.0, p0.norm()))
      cylinder(b, p0, p1, style.radius, sides);
  }
  for (int i = 0; i < np; ++i)
    if (used[static_cast<std::size_t>(i)])
      ball(b, points.row(i).transpose(), style.radius * style.ball_scale, sides);
  surface::TriMesh m;
  const auto nv = static_cast<Eigen::Index>(b.v.size());
  m.V.resize(nv, 3);
  m.N.resize(nv, 3);
  m.C.resize(nv, 3);
  for (Eigen::Index k = 0; k < nv; ++k) {
    m.V.row(k) = b.v[static_cast<std::size_t>(k)].transpose();
    m.N.row(k) = b.n[static_cast<std::size_t>(k)].transpose();
    m.C.row(k) = style.colour.transpose();
  }
  m.F.resize(static_cast<Eigen::Index>(b.f.size()), 3);
  for (std::size_t k = 0; k < b.f.size(); ++k)
    m.F.row(static_cast<Eigen::Index>(k)) = b.f[k].transpose();
  return m;
}

}  // namespace toonstage::render
