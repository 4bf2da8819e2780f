#include "core/motion/marker_pose.hpp"

#include "core/common/error.hpp"

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace toonstage::motion {

bool measured(JointState s) {
  return s == JointState::kSolved || s == JointState::kPartial;
}

namespace {

constexpr int kZyx[3] = {2, 1, 0};  // Zrotation Yrotation Xrotation: R = Rz·Ry·Rx

double median(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

MarkerPoseSolver::MarkerPoseSolver(const MarkerSet& set, const MarkerBinding& binding,
                                   MarkerPoseOptions options)
    : binding_(binding), options_(options) {
  if (set.hierarchy.empty()) throw Error("marker set '" + set.name + "' has no hierarchy");
  if (!binding.skeleton || binding.skeleton->size() != static_cast<int>(set.hierarchy.size()))
    throw std::invalid_argument("MarkerPoseSolver: the binding is not on the set's hierarchy");
  if (options_.calibration_frames < 1)
    throw std::invalid_argument("MarkerPoseSolver: calibration_frames must be >= 1");
  const std::vector<Channel> root = {Channel::kXposition, Channel::kYposition, Channel::kZposition,
                                     Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
  const std::vector<Channel> rot = {Channel::kZrotation, Channel::kYrotation, Channel::kXrotation};
  set_rest_ = !set.rest_offsets.empty();
  const std::size_t n = set.hierarchy.size();
  rest_direction_.assign(n, Eigen::Vector3d::Zero());
  for (std::size_t j = 0; j < n; ++j) {
    const auto& [name, parent] = set.hierarchy[j];
    Eigen::Vector3d offset = Eigen::Vector3d::Zero();
    if (set_rest_ && j > 0) {
      offset = set.rest_offsets[j] * binding.set_to_skeleton;
      if (offset.norm() > 0.0) rest_direction_[j] = offset.normalized();
    }
    skeleton_.add_joint(name, parent.empty() ? -1 : skeleton_.find(parent), offset,
                        j == 0 ? root : rot);
  }
  length_samples_.assign(n, {});
  length_frozen_.assign(n, false);
  markers_of_.assign(n, {});
  marker_rest_.assign(n, {});
  marker_rest_known_.assign(n, {});
  // A marker turns the segment it is attached to (its MarkerDef joint), not the other joints
  // the set solves from the same cluster.
  for (std::size_t m = 0; m < binding.marker_joint.size(); ++m) {
    const auto ju = static_cast<std::size_t>(binding.marker_joint[m]);
    markers_of_[ju].push_back(static_cast<int>(m));
    marker_rest_[ju].push_back(set_rest_ ? binding.offsets[m] : Eigen::Vector3d::Zero());
    marker_rest_known_[ju].push_back(set_rest_);
  }
  reset();
}

void MarkerPoseSolver::reset() {
  const auto n = static_cast<std::size_t>(skeleton_.size());
  global_.assign(n, Eigen::Matrix3d::Identity());
  local_.assign(n, Eigen::Matrix3d::Identity());
  euler_.assign(n, Eigen::Vector3d::Zero());
  have_previous_ = false;
}

Eigen::Matrix3d MarkerPoseSolver::fit(int /*joint*/, const std::vector<Vector>& v,
                                      const Eigen::Matrix3d& predicted) {
  if (v.empty()) return predicted;
  if (v.size() >= 2) {
    // Weighted Kabsch on unit vectors (rotation only, no centroid: they all start at the joint).
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    for (const auto& x : v) H += x.rest * x.observed.transpose();
    const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Eigen::Vector3d s = svd.singularValues();
    if (s[1] > 1e-2 * s[0]) {
      Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
      if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1.0;
      return svd.matrixV() * D * svd.matrixU().transpose();
    }
  }
  // One direction (or all parallel): swing the predicted frame by the shortest arc, keeping
  // its twist about that direction.
  const Eigen::Vector3d from = predicted * v.front().rest;
  return Eigen::Quaterniond::FromTwoVectors(from, v.front().observed).toRotationMatrix() *
         predicted;
}

void MarkerPoseSolver::calibrate(const JointSolution& sol) {
  bool changed = false;
  bool all_frozen = true;
  for (int c = 1; c < skeleton_.size(); ++c) {
    const auto cu = static_cast<std::size_t>(c);
    if (length_frozen_[cu]) continue;
    const int p = skeleton_.joint(c).parent;
    if (measured(sol.state[cu]) && measured(sol.state[static_cast<std::size_t>(p)])) {
      length_samples_[cu].push_back((sol.positions.row(c) - sol.positions.row(p)).norm());
      const double len = median(length_samples_[cu]);
      const Eigen::Vector3d offset = rest_direction_[cu] * len;
      if (offset != skeleton_.joint(c).offset) {
        skeleton_.joint(c).offset = offset;
        changed = true;
      }
      if (static_cast<int>(length_samples_[cu].size()) >= options_.calibration_frames)
        length_frozen_[cu] = true;
    }
    all_frozen = all_frozen && length_frozen_[cu];
  }
  if (changed) ++calibration_version_;
  calibrated_ = all_frozen;
}

void MarkerPoseSolver::solve(const Eigen::MatrixX3d& markers, std::span<const std::uint8_t> valid,
                             const JointSolution& sol, std::span<double> pose) {
  const int n = skeleton_.size();
  if (pose.size() != static_cast<std::size_t>(skeleton_.channel_count()) ||
      sol.state.size() != static_cast<std::size_t>(n))
    throw std::invalid_argument("MarkerPoseSolver: sizes do not match the skeleton");
  // Rest directions of bones first seen now are learnt after their parent's fit (below), and
  // the lengths come from the frames where both ends are measured.
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const int parent = skeleton_.joint(j).parent;
    const bool here = measured(sol.state[ju]);
    const Eigen::Vector3d pj = sol.positions.row(j).transpose();
    scratch_.clear();
    if (here) {
      for (int c : skeleton_.joint(j).children) {
        const auto cu = static_cast<std::size_t>(c);
        if (!measured(sol.state[cu])) continue;
        const Eigen::Vector3d o = sol.positions.row(c).transpose() - pj;
        if (o.norm() < 1e-9 || rest_direction_[cu].isZero()) continue;
        scratch_.push_back({rest_direction_[cu], o.normalized()});
      }
      for (std::size_t k = 0; k < markers_of_[ju].size(); ++k) {
        const int m = markers_of_[ju][k];
        if (!valid[static_cast<std::size_t>(m)] || !marker_rest_known_[ju][k]) continue;
        const Eigen::Vector3d o = markers.row(m).transpose() - pj;
        const Eigen::Vector3d& r = marker_rest_[ju][k];
        if (o.norm() < 1e-9 || r.norm() < 1e-9 || !o.allFinite()) continue;
        scratch_.push_back({r.normalized(), o.normalized()});
      }
    }
    const Eigen::Matrix3d predicted =
        parent < 0 ? global_[0]
                   : Eigen::Matrix3d(global_[static_cast<std::size_t>(parent)] * local_[ju]);
    global_[ju] = fit(j, scratch_, predicted);
    if (here && !set_rest_) {
      // The rest frame is the world at the joint's first measured frame; vectors first seen
      // later are brought back into it through this frame's fit.
      for (int c : skeleton_.joint(j).children) {
        const auto cu = static_cast<std::size_t>(c);
        if (!rest_direction_[cu].isZero() || !measured(sol.state[cu])) continue;
        const Eigen::Vector3d o = sol.positions.row(c).transpose() - pj;
        if (o.norm() > 1e-9) rest_direction_[cu] = global_[ju].transpose() * o.normalized();
      }
      for (std::size_t k = 0; k < markers_of_[ju].size(); ++k) {
        const int m = markers_of_[ju][k];
        if (marker_rest_known_[ju][k] || !valid[static_cast<std::size_t>(m)]) continue;
        const Eigen::Vector3d o = markers.row(m).transpose() - pj;
        if (!o.allFinite() || o.norm() < 1e-9) continue;
        marker_rest_[ju][k] = global_[ju].transpose() * o;
        marker_rest_known_[ju][k] = true;
      }
    }
    local_[ju] =
        parent < 0
            ? global_[ju]
            : Eigen::Matrix3d(global_[static_cast<std::size_t>(parent)].transpose() * global_[ju]);
  }
  calibrate(sol);
  // The root's translation: its solved (or held) position; without one, the centroid of the
  // visible markers; without those, where it was.
  const JointState rs = sol.state[0];
  Eigen::Vector3d root = Eigen::Vector3d(pose[0], pose[1], pose[2]);
  if (rs != JointState::kMissing && rs != JointState::kUnsolved) {
    root = sol.positions.row(0).transpose();
  } else {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    int count = 0;
    for (Eigen::Index k = 0; k < markers.rows(); ++k) {
      if (valid[static_cast<std::size_t>(k)] && markers.row(k).allFinite()) {
        c += markers.row(k).transpose();
        ++count;
      }
    }
    if (count)
      root = c / count;
    else if (!have_previous_)
      root.setZero();
  }
  for (int a = 0; a < 3; ++a) pose[static_cast<std::size_t>(a)] = root[a];
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    const Eigen::Vector3d e =
        euler_nearest(local_[ju], kZyx, have_previous_ ? euler_[ju] : Eigen::Vector3d::Zero());
    euler_[ju] = e;
    const auto first =
        static_cast<std::size_t>(skeleton_.joint(j).first_channel) + (j == 0 ? 3 : 0);
    for (int a = 0; a < 3; ++a) pose[first + static_cast<std::size_t>(a)] = e[a];
  }
  have_previous_ = true;
}

}  // namespace toonstage::motion
