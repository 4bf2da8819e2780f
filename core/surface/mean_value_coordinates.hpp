#pragma once
// Mean value coordinates of points with respect to a closed triangle cage (Ju, Schaefer and
// Warren 2005, "Mean value coordinates for closed triangular meshes"): closed-form, smooth
// inside the cage, partition of unity and linear precision (sum_j w_j c_j = p) everywhere; they
// can be negative for non-convex cages. A point on a cage face gets that face's barycentric
// coordinates, a point at a cage vertex that vertex's indicator.
#include "core/surface/mesh.hpp"

#include <Eigen/Core>

namespace toonstage::surface {

// Weights of one point: w (size #cage vertices) is overwritten. u and d are scratch buffers of
// #cage vertices (x 3, x 1) so that a caller evaluating many points does not allocate.
void mean_value_coordinates(const TriMesh& cage, const Eigen::Vector3d& p,
                            Eigen::Ref<Eigen::VectorXd> w, Eigen::MatrixX3d& u, Eigen::VectorXd& d);

// Weights of every point: #points by #cage vertices (dense).
Eigen::MatrixXd mean_value_coordinates(const TriMesh& cage, const Eigen::MatrixXd& points);

}  // namespace toonstage::surface
