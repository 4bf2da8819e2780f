#pragma once
// Skinning of a template mesh from a (possibly stretched) skeleton pose (paper §4.1, Fig. 4):
// linear blend skinning (LBS) and dual-quaternion skinning (DQS).
//
// A stretched bone scales the skin along the bone's own axis (and, with volume preservation,
// by 1/sqrt(s) across it) in that joint's rest frame only: the scale never propagates to the
// children through the hierarchy, so the shear artefact of scaled bone matrices (paper,
// Limitations) cannot appear. Joint j's skinning map is
//     x -> q'_j + R'_j S_j (x - p_j)
// with p_j the rest position, q'_j the posed (stretched) position, S_j the stretch about the rest
// bone direction d_j and R'_j the FK rotation turned so that R'_j d_j points at the stretched
// child. LBS blends these affine maps; DQS applies the blended stretch in rest space first, then
// blends the rigid parts as dual quaternions (no candy-wrapper collapse).
#include "core/motion/skeleton.hpp"
#include "core/surface/mesh.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SparseCore>

#include <span>
#include <vector>

namespace toonstage::surface {

// Skin weights: #V by #joints (the skeleton's joint count), rows sum to 1.
using SkinWeights = Eigen::SparseMatrix<double, Eigen::RowMajor, int>;

enum class SkinningMethod { kLinear, kDualQuaternion };

struct SkinningOptions {
  SkinningMethod method = SkinningMethod::kDualQuaternion;
  // Squash across a stretched bone by 1/sqrt(s) so the bone's volume is kept.
  bool preserve_volume = true;
};

// One joint's skinning transform for the current pose.
struct JointPose {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // R'_j
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      // q'_j
  double stretch = 1.0;                                    // s_j along the rest bone
};

// Checks W against a mesh and skeleton: shape, finite non-negative entries, rows summing to 1
// within `tolerance`. Throws std::invalid_argument naming the first bad row.
void validate_weights(const SkinWeights& W, int vertex_count, int joint_count,
                      double tolerance = 1e-6);

// Keeps the `max_influences` largest weights of every row (and drops those below `min_weight`),
// then renormalises rows to 1.
SkinWeights prune_weights(const SkinWeights& W, int max_influences, double min_weight = 0.0);

class Skinner {
 public:
  // rest_V: #V by 3 bind-pose vertices; the bind pose is the skeleton's rest pose.
  Skinner(const motion::Skeleton& skeleton, const Eigen::MatrixXd& rest_V, SkinWeights W,
          SkinningOptions options = {});

  const motion::Skeleton& skeleton() const { return skeleton_; }
  const SkinningOptions& options() const { return options_; }
  void set_options(const SkinningOptions& options) { options_ = options; }
  int vertex_count() const { return static_cast<int>(rest_.rows()); }

  // Rigid pose from one frame of channel values (forward kinematics).
  void pose_from_frame(std::span<const double> frame);
  // Stretched pose: rotations from `frame`'s FK, joint positions from `stretched` (#joints by 3,
  // e.g. the stretch solver's output). Bone j stretches by |q'_c - q'_j| / |p_c - p_j| towards
  // its only non-degenerate child c.
  void pose_from_stretched(std::span<const double> frame, const Eigen::MatrixX3d& stretched);
  // Pose from global joint positions alone (the live marker path, no inverse kinematics): every
  // joint starts from `root_rotation` (the root's fitted orientation, identity when unknown) and
  // is turned by the shortest arc so its bone points at its child, so bones follow the markers
  // but twist about a bone axis only comes from the root.
  void pose_from_positions(const Eigen::Matrix3d& root_rotation, const Eigen::MatrixX3d& positions);
  // Directly set joint poses (size skeleton().size()).
  void set_poses(std::span<const JointPose> poses);
  const std::vector<JointPose>& poses() const { return poses_; }

  // Skins the bind mesh with the current pose into V (#V by 3). V is resized only when its shape
  // differs, so a caller that reuses V runs allocation-free.
  void skin(Eigen::MatrixXd& V) const;

 private:
  void update_transforms();
  void turn_to_stretched(const Eigen::MatrixX3d& stretched);

  motion::Skeleton skeleton_;
  Eigen::MatrixXd rest_;
  SkinWeights W_;
  SkinningOptions options_;
  Eigen::MatrixX3d rest_positions_;
  std::vector<int> bone_child_;            // the stretchable child of each joint, or -1
  std::vector<Eigen::Vector3d> bone_dir_;  // unit rest bone direction (when bone_child_ >= 0)
  std::vector<double> bone_length_;
  std::vector<JointPose> poses_;
  std::vector<Eigen::Affine3d> fk_;  // scratch
  // Per-joint blended quantities, refreshed when the pose changes.
  std::vector<Eigen::Matrix3d> linear_;   // R'_j S_j
  std::vector<Eigen::Vector3d> offset_;   // q'_j - R'_j S_j p_j
  std::vector<Eigen::Matrix3d> stretch_;  // S_j
  std::vector<Eigen::Quaterniond> real_;  // rigid part as a dual quaternion
  std::vector<Eigen::Quaterniond> dual_;
};

}  // namespace toonstage::surface
