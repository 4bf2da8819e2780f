#pragma once
// Small procedural meshes for the appearance, render and surface tests (until, and besides, the
// simulated performer).
#include <Eigen/Core>

#include <cmath>

#include "core/surface/mesh.hpp"

namespace toonstage::test {

// UV sphere of `radius` at `centre`: rings x segments quads, CCW seen from outside, exact
// normals, colour C = f(normal) if `coloured` (a smooth pattern with a known value per vertex).
inline surface::TriMesh uv_sphere(double radius, const Eigen::Vector3d& centre, int rings = 32,
                                  int segments = 64, bool coloured = true) {
  surface::TriMesh m;
  const int nv = (rings - 1) * segments + 2;
  m.V.resize(nv, 3);
  m.N.resize(nv, 3);
  int k = 0;
  m.N.row(k) << 0, 1, 0;
  ++k;
  for (int r = 1; r < rings; ++r) {
    const double th = M_PI * r / rings;
    for (int s = 0; s < segments; ++s, ++k) {
      const double ph = 2 * M_PI * s / segments;
      m.N.row(k) << std::sin(th) * std::cos(ph), std::cos(th), -std::sin(th) * std::sin(ph);
    }
  }
  m.N.row(k) << 0, -1, 0;
  for (int i = 0; i < nv; ++i) m.V.row(i) = centre.transpose() + radius * m.N.row(i);
  const int nf = 2 * segments * (rings - 1);
  m.F.resize(nf, 3);
  int f = 0;
  auto ring = [&](int r, int s) { return 1 + (r - 1) * segments + (s % segments); };
  for (int s = 0; s < segments; ++s) m.F.row(f++) << 0, ring(1, s), ring(1, s + 1);
  for (int r = 1; r < rings - 1; ++r)
    for (int s = 0; s < segments; ++s) {
      m.F.row(f++) << ring(r, s), ring(r + 1, s), ring(r + 1, s + 1);
      m.F.row(f++) << ring(r, s), ring(r + 1, s + 1), ring(r, s + 1);
    }
  for (int s = 0; s < segments; ++s)
    m.F.row(f++) << nv - 1, ring(rings - 1, s + 1), ring(rings - 1, s);
  if (coloured) {
    m.C.resize(nv, 3);
    for (int i = 0; i < nv; ++i) {
      const Eigen::Vector3d n = m.N.row(i);
      m.C.row(i) << static_cast<float>(0.5 + 0.4 * n.x()), static_cast<float>(0.5 + 0.4 * n.y()),
          static_cast<float>(0.5 + 0.4 * n.z());
    }
  }
  return m;
}

// Unit cube [0, 1]^3: vertex i at (i & 1, (i >> 1) & 1, (i >> 2) & 1), 12 triangles,
// counter-clockwise seen from outside.
inline surface::TriMesh unit_cube() {
  surface::TriMesh m;
  m.V.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.V.row(i) << (i & 1), (i >> 1) & 1, (i >> 2) & 1;
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3,  // z = 0
      4, 5, 6, 5, 7, 6,     // z = 1
      0, 1, 4, 1, 5, 4,     // y = 0
      2, 6, 3, 3, 6, 7,     // y = 1
      0, 4, 2, 2, 4, 6,     // x = 0
      1, 3, 5, 3, 7, 5;     // x = 1
  return m;
}

}  // namespace toonstage::test
