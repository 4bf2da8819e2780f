#include "core/surface/skinning.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace toonstage::surface {

void validate_weights(const SkinWeights& W, int vertex_count, int joint_count, double tolerance) {
  if (W.rows() != vertex_count || W.cols() != joint_count) {
    throw std::invalid_argument("skin weights are " + std::to_string(W.rows()) + " x " +
                                std::to_string(W.cols()) + ", expected " +
                                std::to_string(vertex_count) + " x " + std::to_string(joint_count));
  }
  for (int i = 0; i < W.outerSize(); ++i) {
    double sum = 0;
    for (SkinWeights::InnerIterator it(W, i); it; ++it) {
      if (!std::isfinite(it.value()) || it.value() < 0) {
        throw std::invalid_argument("skin weights: vertex " + std::to_string(i) +
                                    " has a negative or non-finite weight");
      }
      sum += it.value();
    }
    if (std::abs(sum - 1.0) > tolerance) {
      throw std::invalid_argument("skin weights: vertex " + std::to_string(i) + " weights sum to " +
                                  std::to_string(sum));
    }
  }
}

SkinWeights prune_weights(const SkinWeights& W, int max_influences, double min_weight) {
  if (max_influences < 1) throw std::invalid_argument("prune_weights: max_influences < 1");
  std::vector<Eigen::Triplet<double>> out;
  out.reserve(static_cast<std::size_t>(W.rows()) * static_cast<std::size_t>(max_influences));
  std::vector<std::pair<double, int>> row;
  for (int i = 0; i < W.outerSize(); ++i) {
    row.clear();
    double total = 0;
    for (SkinWeights::InnerIterator it(W, i); it; ++it) {
      total += std::max(it.value(), 0.0);
      row.emplace_back(it.value(), static_cast<int>(it.col()));
    }
    std::sort(row.begin(), row.end(), [](const auto& a, const auto& b) {
      return a.first > b.first || (a.first == b.first && a.second < b.second);
    });
    if (row.size() > static_cast<std::size_t>(max_influences)) {
      row.resize(static_cast<std::size_t>(max_influences));
    }
    double sum = 0;
    std::size_t kept = 0;
    for (const auto& [w, j] : row) {
      // The strongest influence always stays, so no vertex is left unweighted.
      if (kept > 0 && (w <= 0 || w < min_weight * total)) break;
      sum += w;
      ++kept;
    }
    for (std::size_t k = 0; k < kept && sum > 0; ++k) {
      out.emplace_back(i, row[k].second, row[k].first / sum);
    }
  }
  SkinWeights P(W.rows(), W.cols());
  P.setFromTriplets(out.begin(), out.end());
  return P;
}

Skinner::Skinner(const motion::Skeleton& skeleton, const Eigen::MatrixXd& rest_V, SkinWeights W,
                 SkinningOptions options)
    : skeleton_(skeleton), rest_(rest_V), W_(std::move(W)), options_(options) {
  if (rest_.cols() != 3) throw std::invalid_argument("Skinner: rest vertices must be #V x 3");
  validate_weights(W_, static_cast<int>(rest_.rows()), skeleton_.size(), 1e-6);
  W_.makeCompressed();
  rest_positions_ = motion::rest_positions(skeleton_);
  const auto n = static_cast<std::size_t>(skeleton_.size());
  bone_child_.assign(n, -1);
  bone_dir_.assign(n, Eigen::Vector3d::UnitX());
  bone_length_.assign(n, 0.0);
  for (int j = 0; j < skeleton_.size(); ++j) {
    // The bone of joint j runs to its only child with a non-zero offset (a joint that branches
    // into several real bones, like Hips or Spine1, does not stretch).
    int child = -1, count = 0;
    for (int c : skeleton_.joint(j).children) {
      const double len = (rest_positions_.row(c) - rest_positions_.row(j)).norm();
      if (len > 1e-9) {
        child = c;
        ++count;
      }
    }
    if (count == 1) {
      const Eigen::Vector3d d = (rest_positions_.row(child) - rest_positions_.row(j)).transpose();
      bone_child_[static_cast<std::size_t>(j)] = child;
      bone_length_[static_cast<std::size_t>(j)] = d.norm();
      bone_dir_[static_cast<std::size_t>(j)] = d.normalized();
    }
  }
  poses_.resize(n);
  for (std::size_t j = 0; j < n; ++j) {
    poses_[j].position = rest_positions_.row(static_cast<Eigen::Index>(j)).transpose();
  }
  linear_.resize(n);
  offset_.resize(n);
  stretch_.resize(n);
  real_.resize(n);
  dual_.resize(n);
  update_transforms();
}

void Skinner::pose_from_frame(std::span<const double> frame) {
  if (static_cast<int>(frame.size()) != skeleton_.channel_count()) {
    throw std::invalid_argument("Skinner: frame has " + std::to_string(frame.size()) +
                                " channels, skeleton has " +
                                std::to_string(skeleton_.channel_count()));
  }
  motion::forward_kinematics(skeleton_, frame, fk_);
  for (std::size_t j = 0; j < poses_.size(); ++j) {
    poses_[j].rotation = fk_[j].linear();
    poses_[j].position = fk_[j].translation();
    poses_[j].stretch = 1.0;
  }
  update_transforms();
}

void Skinner::pose_from_stretched(std::span<const double> frame,
                                  const Eigen::MatrixX3d& stretched) {
  if (static_cast<int>(frame.size()) != skeleton_.channel_count()) {
    throw std::invalid_argument("Skinner: frame channel count does not match the skeleton");
  }
  motion::forward_kinematics(skeleton_, frame, fk_);
  for (std::size_t j = 0; j < poses_.size(); ++j) poses_[j].rotation = fk_[j].linear();
  turn_to_stretched(stretched);
}

void Skinner::pose_from_positions(const Eigen::Matrix3d& root_rotation,
                                  const Eigen::MatrixX3d& positions) {
  for (auto& pose : poses_) pose.rotation = root_rotation;
  turn_to_stretched(positions);
}

void Skinner::turn_to_stretched(const Eigen::MatrixX3d& stretched) {
  if (stretched.rows() != skeleton_.size()) {
    throw std::invalid_argument("Skinner: stretched positions must be #joints x 3");
  }
  for (std::size_t j = 0; j < poses_.size(); ++j) {
    JointPose& pose = poses_[j];
    pose.position = stretched.row(static_cast<Eigen::Index>(j)).transpose();
    pose.stretch = 1.0;
    const int c = bone_child_[j];
    if (c < 0) continue;
    const Eigen::Vector3d bone = stretched.row(c).transpose() - pose.position;
    const double len = bone.norm();
    if (len < 1e-12) continue;  // a collapsed bone keeps its FK frame and unit stretch
    pose.stretch = len / bone_length_[j];
    // Turn the frame so the rest bone axis points at the stretched child.
    const Eigen::Vector3d from = pose.rotation * bone_dir_[j];
    pose.rotation =
        Eigen::Quaterniond::FromTwoVectors(from, bone / len).toRotationMatrix() * pose.rotation;
  }
  update_transforms();
}

void Skinner::set_poses(std::span<const JointPose> poses) {
  if (poses.size() != poses_.size()) {
    throw std::invalid_argument("Skinner::set_poses: need one pose per joint");
  }
  std::copy(poses.begin(), poses.end(), poses_.begin());
  update_transforms();
}

void Skinner::update_transforms() {
  for (std::size_t j = 0; j < poses_.size(); ++j) {
    const JointPose& pose = poses_[j];
    const Eigen::Vector3d p = rest_positions_.row(static_cast<Eigen::Index>(j)).transpose();
    Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
    if (bone_child_[j] >= 0 && pose.stretch != 1.0) {
      const double s = pose.stretch;
      const double across = options_.preserve_volume ? 1.0 / std::sqrt(s) : 1.0;
      const Eigen::Vector3d& d = bone_dir_[j];
      const Eigen::Matrix3d along = d * d.transpose();
      S = s * along + across * (Eigen::Matrix3d::Identity() - along);
    }
    stretch_[j] = S;
    linear_[j] = pose.rotation * S;
    offset_[j] = pose.position - linear_[j] * p;
    // Rigid part x -> R x + (q - R p) as a unit dual quaternion (real r, dual 0.5 t r).
    const Eigen::Quaterniond r(pose.rotation);
    const Eigen::Vector3d t = pose.position - pose.rotation * p;
    const Eigen::Quaterniond tq(0, t.x(), t.y(), t.z());
    Eigen::Quaterniond d = tq * r;
    d.coeffs() *= 0.5;
    real_[j] = r;
    dual_[j] = d;
  }
}

void Skinner::skin(Eigen::MatrixXd& V) const {
  if (V.rows() != rest_.rows() || V.cols() != 3) V.resize(rest_.rows(), 3);
  const Eigen::Index n = rest_.rows();
  const Eigen::MatrixX3d& P = rest_positions_;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d x = rest_.row(i).transpose();
    if (options_.method == SkinningMethod::kLinear) {
      Eigen::Vector3d y = Eigen::Vector3d::Zero();
      for (SkinWeights::InnerIterator it(W_, i); it; ++it) {
        const auto j = static_cast<std::size_t>(it.col());
        y += it.value() * (linear_[j] * x + offset_[j]);
      }
      V.row(i) = y.transpose();
      continue;
    }
    // DQS with stretch: blend the stretches about the rest joints first, then the rigid parts.
    Eigen::Vector3d xs = Eigen::Vector3d::Zero();
    Eigen::Vector4d real = Eigen::Vector4d::Zero(), dual = Eigen::Vector4d::Zero();
    const Eigen::Vector4d* pivot = nullptr;
    for (SkinWeights::InnerIterator it(W_, i); it; ++it) {
      const auto j = static_cast<std::size_t>(it.col());
      const double w = it.value();
      const Eigen::Vector3d pj = P.row(static_cast<Eigen::Index>(j)).transpose();
      xs += w * (pj + stretch_[j] * (x - pj));
      // Keep every quaternion in the hemisphere of the first so the blend takes the short way.
      const Eigen::Vector4d& q = real_[j].coeffs();
      if (!pivot) pivot = &q;
      const double sign = pivot->dot(q) < 0 ? -1.0 : 1.0;
      real += sign * w * q;
      dual += sign * w * dual_[j].coeffs();
    }
    const double len = real.norm();
    if (len < 1e-12) {
      V.row(i) = xs.transpose();
      continue;
    }
    real /= len;
    dual /= len;
    const Eigen::Quaterniond r(real(3), real(0), real(1), real(2));
    const Eigen::Quaterniond d(dual(3), dual(0), dual(1), dual(2));
    // Translation t = 2 d r*.
    const Eigen::Quaterniond tq = d * r.conjugate();
    const Eigen::Vector3d t = 2.0 * tq.vec();
    V.row(i) = (r * xs + t).transpose();
  }
}

}  // namespace toonstage::surface
