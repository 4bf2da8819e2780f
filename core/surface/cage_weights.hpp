#pragma once
// Cage weights as used by the cage filter: reduction to a sparse W and the property errors that
// cage-bind reports and the tests check.
#include "core/surface/mesh.hpp"

#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace toonstage::surface {

// #points by #cage vertices, row-major so a row (one vertex) is contiguous.
using CageWeights = Eigen::SparseMatrix<double, Eigen::RowMajor, int>;

// Keeps, per row, the `k` largest-magnitude weights (k <= 0: all) that are also >= `threshold`
// in magnitude (the largest always stays), then renormalises the row to sum to 1.
CageWeights reduce_weights(const Eigen::MatrixXd& W, int k, double threshold = 0.0);

struct CoordinateErrors {
  double partition_of_unity = 0;  // max_i |sum_j w_ij - 1|
  double linear_precision = 0;    // max_i |sum_j w_ij c_j - p_i|  (model units)
  double min_weight = 0;          // most negative weight (0 when all are non-negative)
  double mean_nonzeros = 0;       // per row
};
CoordinateErrors coordinate_errors(const Eigen::MatrixXd& W, const TriMesh& cage,
                                   const Eigen::MatrixXd& points);
CoordinateErrors coordinate_errors(const CageWeights& W, const TriMesh& cage,
                                   const Eigen::MatrixXd& points);

}  // namespace toonstage::surface
