#pragma once
// Carries global joint positions solved on one skeleton (a marker set's hierarchy, the live
// path's skeleton) over to a template skeleton by joint name, for Skinner::pose_from_positions.
// Target joints without a namesake (end sites, extra joints of a rigged character) are placed
// from their parent at their rest offset, turned like the parent's own bone, so finger, toe and
// head ends continue their limb; a child of the root is turned by the root rotation.
#include <Eigen/Core>

#include <string>
#include <vector>

#include "core/motion/skeleton.hpp"

namespace toonstage::surface {

class PositionRetarget {
 public:
  // Throws std::invalid_argument when no target joint has a namesake among `source_names`.
  PositionRetarget(const motion::Skeleton& target, const std::vector<std::string>& source_names);
  int matched_joints() const { return matched_; }
  int target_joints() const { return static_cast<int>(source_of_.size()); }
  // source: #source joints by 3 (global); out: #target joints by 3 (global).
  void map(const Eigen::MatrixX3d& source, const Eigen::Matrix3d& root_rotation,
           Eigen::MatrixX3d& out) const;

 private:
  std::vector<int> source_of_;  // per target joint: source joint index or -1
  std::vector<int> parent_;
  Eigen::MatrixX3d rest_;  // target rest positions
  int matched_ = 0;
};

}  // namespace toonstage::surface
