#include "core/surface/position_retarget.hpp"

#include <Eigen/Geometry>

#include <stdexcept>

namespace toonstage::surface {

PositionRetarget::PositionRetarget(const motion::Skeleton& target,
                                   const std::vector<std::string>& source_names)
    : rest_(motion::rest_positions(target)) {
  const int n = target.size();
  source_of_.assign(static_cast<std::size_t>(n), -1);
  parent_.resize(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    const auto& joint = target.joint(j);
    parent_[static_cast<std::size_t>(j)] = joint.parent;
    if (joint.parent >= j) throw std::invalid_argument("PositionRetarget: parents must come first");
    if (joint.is_end_site) continue;
    for (std::size_t s = 0; s < source_names.size(); ++s) {
      if (source_names[s] == joint.name) {
        source_of_[static_cast<std::size_t>(j)] = static_cast<int>(s);
        ++matched_;
        break;
      }
    }
  }
  if (matched_ == 0) {
    throw std::invalid_argument("PositionRetarget: no joint of the template skeleton ('" +
                                (n > 0 ? target.joint(0).name : std::string()) +
                                "', ...) has a namesake in the solved skeleton");
  }
}

void PositionRetarget::map(const Eigen::MatrixX3d& source, const Eigen::Matrix3d& root_rotation,
                           Eigen::MatrixX3d& out) const {
  const auto n = static_cast<Eigen::Index>(source_of_.size());
  out.resize(n, 3);
  for (Eigen::Index j = 0; j < n; ++j) {
    const int s = source_of_[static_cast<std::size_t>(j)];
    const int p = parent_[static_cast<std::size_t>(j)];
    if (s >= 0 && s < source.rows()) {
      out.row(j) = source.row(s);
      continue;
    }
    if (p < 0) {  // an unmatched root sits where the first solved joint is
      out.row(j) =
          source.rows() > 0 ? Eigen::RowVector3d(source.row(0)) : Eigen::RowVector3d::Zero();
      continue;
    }
    Eigen::Matrix3d turn = root_rotation;
    const int g = parent_[static_cast<std::size_t>(p)];
    if (g >= 0) {
      const Eigen::Vector3d rest_bone = root_rotation * (rest_.row(p) - rest_.row(g)).transpose();
      const Eigen::Vector3d bone = (out.row(p) - out.row(g)).transpose();
      if (rest_bone.norm() > 1e-9 && bone.norm() > 1e-9) {
        turn =
            Eigen::Quaterniond::FromTwoVectors(rest_bone, bone).toRotationMatrix() * root_rotation;
      }
    }
    out.row(j) = out.row(p) + (turn * (rest_.row(j) - rest_.row(p)).transpose()).transpose();
  }
}

}  // namespace toonstage::surface
