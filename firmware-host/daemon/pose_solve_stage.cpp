#include "firmware-host/daemon/pose_solve_stage.hpp"

#include <algorithm>
#include <cmath>

#include "core/common/log.hpp"

namespace toonstage::host {

PoseJoints pose_joints(const motion::Skeleton& s) {
  PoseJoints out;
  std::vector<int> index_of(static_cast<std::size_t>(s.size()), -1);
  for (int j = 0; j < s.size(); ++j) {
    const auto& jt = s.joint(j);
    if (jt.is_end_site) continue;
    index_of[static_cast<std::size_t>(j)] = static_cast<int>(out.joints.size());
    out.joints.push_back(j);
    out.names.push_back(jt.name);
    out.parents.push_back(jt.parent < 0 ? -1 : index_of[static_cast<std::size_t>(jt.parent)]);
  }
  return out;
}

PoseSolveStage::PoseSolveStage(const DaemonConfig& config, const drivers::SkeletalStream* skeletal,
                               const std::vector<std::string>& labels) {
  auto logger = log::get("pipeline");
  set_ = config.markers.marker_set.empty()
             ? motion::cmu31_marker_set()
             : motion::load_marker_set(config.resolve(config.markers.marker_set));
  if (skeletal) {
    skeletal_ = true;
    source_skeleton_ = skeletal->skeleton;
    metres_per_unit_ = skeletal->metres_per_unit;
    last_pose_.assign(static_cast<std::size_t>(source_skeleton_.channel_count()), 0.0);
    logger->info("poses: the source's own {}-joint skeleton ({} m per unit)",
                 source_skeleton_.size(), metres_per_unit_);
    return;
  }
  hierarchy_ = motion::skeleton_from_hierarchy(set_);
  binding_ =
      std::make_unique<motion::MarkerBinding>(motion::bind_marker_set(set_, hierarchy_, 1.0));
  solver_ = std::make_unique<motion::MarkerSolver>(*binding_);
  poser_ = std::make_unique<motion::MarkerPoseSolver>(set_, *binding_);
  z_up_ = config.markers.up_axis == "z" ||
          (config.markers.up_axis == "auto" && config.markers.backend == "c3d-playback");
  if (!labels.empty()) {
    set_index_of_id_ = motion::match_labels(set_, labels);
    const motion::MarkerCoverage c = motion::marker_coverage(set_, set_index_of_id_);
    logger->info("markers: {} of the source's {} labels are in marker set '{}' ({} markers)",
                 c.found, labels.size(), set_.name, set_.markers.size());
    // A set made for another lab's labels gives a collapsed figure: refused with what is missing.
    if (!c.usable(set_)) {
      throw Error("markers.marker_set: " + motion::describe_coverage(set_, c, labels.size()) +
                  ". Write a marker set for these labels (the format: "
                  "config/marker-sets/cmu-31.yaml) and name it in markers.marker_set");
    }
  }
  markers_.setZero(static_cast<Eigen::Index>(set_.markers.size()), 3);
  valid_.assign(set_.markers.size(), 0);
  last_pose_.assign(static_cast<std::size_t>(poser_->skeleton().channel_count()), 0.0);
}

PoseSolveStage::~PoseSolveStage() = default;

const motion::Skeleton& PoseSolveStage::skeleton() const {
  return skeletal_ ? source_skeleton_ : poser_->skeleton();
}

std::uint64_t PoseSolveStage::calibration_version() const {
  return skeletal_ ? 0 : poser_->calibration_version();
}

void PoseSolveStage::reset() {
  if (solver_) solver_->reset();
  if (poser_) poser_->reset();  // the calibration stays: the same performer
}

void PoseSolveStage::push(FramePtr f, const Emit& emit) {
  const stage::MarkerFrame& mf = *f->markers;
  if (skeletal_) {
    const bool ok =
        mf.pose.size() == last_pose_.size() &&
        std::all_of(mf.pose.begin(), mf.pose.end(), [](double v) { return std::isfinite(v); });
    if (ok) {
      last_pose_ = mf.pose;
    } else {
      ++bad_frames_;  // the previous pose is held: never a flung figure
    }
    f->pose = last_pose_;
    emit(std::move(f));
    return;
  }
  const auto n_markers = markers_.rows();
  markers_.setZero();
  std::fill(valid_.begin(), valid_.end(), 0);
  for (const auto& m : mf.markers) {
    int k = static_cast<int>(m.id);
    if (!set_index_of_id_.empty()) k = m.id < set_index_of_id_.size() ? set_index_of_id_[m.id] : -1;
    if (k < 0 || k >= n_markers || !m.valid() || !m.position.allFinite()) continue;
    const Eigen::Vector3d p = m.position.cast<double>();
    markers_.row(k) = z_up_ ? Eigen::RowVector3d(p.x(), p.z(), -p.y()) : p.transpose();
    valid_[static_cast<std::size_t>(k)] = 1;
  }
  solver_->solve(markers_, valid_, solution_);
  if (!warned_unsolved_) {
    const auto unsolved = std::count_if(solution_.state.begin(), solution_.state.end(), [](auto s) {
      return s == motion::JointState::kUnsolved || s == motion::JointState::kMissing;
    });
    if (unsolved > 0) {
      log::get("pipeline")
          ->warn(
              "markers: {} of {} joints have no markers in this frame (each holds its "
              "rotation and bone length)",
              unsolved, solution_.state.size());
      warned_unsolved_ = true;
    }
  }
  poser_->solve(markers_, valid_, solution_, last_pose_);
  f->pose = last_pose_;
  const auto rotations = poser_->local_rotations();
  f->local_rotations.assign(rotations.begin(), rotations.end());
  emit(std::move(f));
}

}  // namespace toonstage::host
