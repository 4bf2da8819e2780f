#pragma once
// The pose path's first stage: what the source delivers → one pose of the pose skeleton.
// - A skeletal source (BVH playback) delivers poses of its own skeleton: they pass as they are,
//   in the source's units (the equivalence with `toonstage stretch` on the same file).
// - A marker source (the hub, the emulator, C3D playback) is solved frame by frame on the
//   marker set: MarkerSolver (joint positions, occlusion: partial/held/missing) then
//   MarkerPoseSolver (a rotation for every joint, bone lengths calibrated from the take's first
//   second), in metres; a Z-up source is turned Y-up first.
#include <memory>
#include <string>
#include <vector>

#include "core/motion/marker_pose.hpp"
#include "core/motion/marker_set.hpp"
#include "drivers/markers/marker_source.hpp"
#include "firmware-host/daemon/config.hpp"
#include "firmware-host/daemon/pose_stage.hpp"

namespace toonstage::host {

class PoseSolveStage final : public PoseStage {
 public:
  // `skeletal`: the source's stream, or null for a marker source with `labels` (empty: the ids
  // are the set's marker indices). Throws Error naming what is wrong: a marker set that cannot
  // solve the source's labels (with the missing markers), a set without a hierarchy.
  PoseSolveStage(const DaemonConfig& config, const drivers::SkeletalStream* skeletal,
                 const std::vector<std::string>& labels);
  ~PoseSolveStage() override;

  const char* name() const override { return "solve"; }
  void push(FramePtr frame, const Emit& emit) override;
  void reset() override;

  bool skeletal() const { return skeletal_; }
  // The pose skeleton: the source's, or the marker set's rotation skeleton (its offsets are
  // refined while the calibration runs: calibration_version()).
  const motion::Skeleton& skeleton() const;
  std::uint64_t calibration_version() const;
  double metres_per_unit() const { return metres_per_unit_; }
  const motion::MarkerSet& marker_set() const { return set_; }
  // Frames whose pose could not be read (a skeletal frame of the wrong size, non-finite values):
  // the previous pose is held.
  std::uint64_t bad_frames() const { return bad_frames_; }

 private:
  bool skeletal_ = false;
  motion::Skeleton source_skeleton_;  // skeletal sources
  double metres_per_unit_ = 1.0;
  motion::MarkerSet set_;
  motion::Skeleton hierarchy_;  // the set's position skeleton (the marker solve's)
  std::unique_ptr<motion::MarkerBinding> binding_;
  std::unique_ptr<motion::MarkerSolver> solver_;
  std::unique_ptr<motion::MarkerPoseSolver> poser_;
  std::vector<int> set_index_of_id_;  // empty: ids are set indices
  bool z_up_ = false;
  Eigen::MatrixX3d markers_;
  std::vector<std::uint8_t> valid_;
  motion::JointSolution solution_;
  std::vector<double> last_pose_;
  std::uint64_t bad_frames_ = 0;
  bool warned_unsolved_ = false;
};

}  // namespace toonstage::host
