#pragma once
// Automatic skin weights by heat diffusion (Baran and Popovic 2007, "Automatic rigging and
// animation of 3D characters", without the visibility test): for every bone j, the equilibrium
//     (-L + M H) w_j = M H p_j
// of heat diffusing over the surface, where L is the cotangent Laplacian, M the lumped
// (barycentric) vertex areas, H_ii = c / d_i^2 with d_i the distance from vertex i to its nearest
// bone, and p_j(i) = 1 when bone j is that nearest bone. One sparse Cholesky factorisation (Eigen
// SimplicialLDLT) serves all bones. A bone belongs to the joint at its start (the joint whose
// transform moves it); zero-length bones are skipped.
#include "core/motion/skeleton.hpp"
#include "core/surface/mesh.hpp"
#include "core/surface/skinning.hpp"

namespace toonstage::surface {

struct HeatWeightOptions {
  double heat = 1.0;       // c: how strongly a vertex is tied to its nearest bone; (0, 100]
  int max_influences = 4;  // weights kept per vertex
  double min_weight = 0.01;
};

// #V by skeleton.size() weights, rows summing to 1. A vertex on no face follows its nearest bone.
// Throws std::invalid_argument when the skeleton has no bone or the system is singular.
SkinWeights heat_weights(const TriMesh& mesh, const motion::Skeleton& skeleton,
                         const HeatWeightOptions& options = {});

}  // namespace toonstage::surface
