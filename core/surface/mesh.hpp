#pragma once
// Triangle mesh as plain matrices (libigl conventions): every module that touches a surface
// (I/O, skinning, cage, appearance, renderer) takes and returns this.
#include <Eigen/Core>

#include <vector>

namespace toonstage::surface {

struct TriMesh {
  Eigen::MatrixXd V;   // #V by 3 vertex positions
  Eigen::MatrixXi F;   // #F by 3 vertex indices, counter-clockwise seen from outside
  Eigen::MatrixXd N;   // #V by 3 unit vertex normals, or empty
  Eigen::MatrixXd UV;  // #V by 2 texture coordinates, or empty
  Eigen::MatrixXf C;   // #V by 3 linear RGB colours in [0, 1], or empty

  int vertex_count() const { return static_cast<int>(V.rows()); }
  int face_count() const { return static_cast<int>(F.rows()); }
};

// Area-weighted unit vertex normals of (V, F), #V by 3.
Eigen::MatrixXd vertex_normals(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

// One-ring neighbours of every vertex (sorted, no duplicates).
std::vector<std::vector<int>> vertex_adjacency(const Eigen::MatrixXi& F, int vertex_count);

// Whether a mesh bounds a solid, and which way its faces wind. kOutward: every edge is run by
// exactly two faces in opposite directions and the enclosed volume is positive (faces
// counter-clockwise seen from outside); kInward: the same with negative volume. kOpen otherwise
// (boundaries, non-manifold or inconsistently wound edges, no volume): back faces may be seen.
// Renderers cull back faces of a closed mesh, hidden from any viewpoint outside it.
enum class Closure { kOpen, kOutward, kInward };
Closure closure(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F);

// Axis-aligned bounds: row 0 min, row 1 max (2 by 3).
Eigen::Matrix<double, 2, 3> bounds(const Eigen::MatrixXd& V);

}  // namespace toonstage::surface
