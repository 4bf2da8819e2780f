#pragma once
// Line figures as meshes the toon renderer can draw: every segment (a bone, a cage edge) a
// closed capped cylinder and every used point a ball, one colour. The pieces are each closed and
// consistently wound, so the renderer culls their back faces like any closed template.
#include <Eigen/Core>

#include <span>
#include <utility>

#include "core/surface/mesh.hpp"

namespace toonstage::render {

struct CapsuleStyle {
  double radius = 0.02;                      // scene units
  double ball_scale = 1.35;                  // joint balls' radius / the segments'
  int sides = 10;                            // facets around a cylinder (>= 3)
  Eigen::Vector3f colour{0.8f, 0.1f, 0.1f};  // linear RGB, into TriMesh::C
};

// points: #P by 3; segments: index pairs into points (zero-length ones draw only their ball).
// Throws toonstage::Error on an index out of range or radius <= 0.
surface::TriMesh capsule_mesh(const Eigen::MatrixX3d& points,
                              std::span<const std::pair<int, int>> segments,
                              const CapsuleStyle& style = {});

}  // namespace toonstage::render
