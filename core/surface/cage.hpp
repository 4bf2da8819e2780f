#pragma once
// Cages for cage-based deformation (paper §4.1, Fig. 6): a closed, coarse triangle mesh that
// encloses the template. Loaded from a file (mesh_io.hpp) or generated here: a subdivided box
// around any mesh, or a default humanoid cage (box-modelled torso with extruded neck/head, arms
// and legs, ~110 handles) fitted to a template rigged with a CMU-named skeleton.
#include "core/motion/skeleton.hpp"
#include "core/surface/mesh.hpp"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace toonstage::surface {

// Generalised winding number of point p with respect to the closed triangle mesh (V, F):
// 1 inside, 0 outside (for a closed, consistently oriented surface).
double winding_number(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F, const Eigen::Vector3d& p);

// Closest point on triangle (a, b, c) to p, with its barycentric coordinates.
Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                                          Eigen::Vector3d* barycentric = nullptr);

// Unsigned distance from p to the surface (V, F); optionally the closest face.
double surface_distance(const Eigen::MatrixXd& V, const Eigen::MatrixXi& F,
                        const Eigen::Vector3d& p, int* face = nullptr);

struct CageReport {
  int boundary_edges = 0;     // edges with one face: the cage is not closed
  int nonmanifold_edges = 0;  // edges with more than two faces (or repeated directed edges)
  double volume = 0;          // signed volume (positive when faces wind outward)
  std::vector<int> outside;   // points not inside the cage by at least the clearance
  bool ok() const {
    return boundary_edges == 0 && nonmanifold_edges == 0 && volume > 0 && outside.empty();
  }
  std::string summary() const;
};

// Checks that the cage is a closed, oriented manifold and that every point (#P by 3) lies
// inside it with at least `clearance` distance to its surface.
CageReport check_cage(const TriMesh& cage, const Eigen::MatrixXd& points, double clearance = 0.0);

// Flips faces so neighbouring faces agree and the volume is positive. Throws
// std::invalid_argument when the cage is not a closed manifold.
void orient_outward(TriMesh& cage);

// Axis-aligned box around V grown by `margin`, with `divisions` segments per axis on its faces.
TriMesh make_box_cage(const Eigen::MatrixXd& V, double margin, const Eigen::Vector3i& divisions);

struct HumanoidCageOptions {
  double margin = 0.02;     // distance kept between the template and the cage, model units
  int max_iterations = 20;  // inflation passes until every vertex is enclosed
};

// A humanoid cage fitted to `mesh` in its rest pose. The skeleton (rest pose = mesh pose) must
// have the CMU joint names (Hips, Spine, Spine1, Head, Left/RightArm, ForeArm, Hand, UpLeg, Leg,
// Foot, ...). Vertices are assigned to their nearest bone; each ring of the cage is sized to the
// vertices of its body chain, then faces are pushed out until every vertex is enclosed with
// `margin` clearance. Throws std::invalid_argument when a joint is missing or enclosure fails.
TriMesh make_humanoid_cage(const TriMesh& mesh, const motion::Skeleton& skeleton,
                           const HumanoidCageOptions& options = {});

// Pushes cage vertices outward (along their normals) until every point is inside with
// `clearance`; returns the number of passes used, or -1 when points are still outside after
// `max_iterations`.
int inflate_to_enclose(TriMesh& cage, const Eigen::MatrixXd& points, double clearance,
                       int max_iterations);

}  // namespace toonstage::surface
