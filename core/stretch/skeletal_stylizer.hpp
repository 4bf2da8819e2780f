#pragma once
// The skeletal squash-and-stretch of the paper's §3 as one streaming stage: the only
// implementation, run by the daemon's pose path frame by frame and by `toonstage stretch` over a
// whole clip (stretch_clip.hpp pushes every frame, then drains), so a file processed offline and
// the same file played through the daemon give the same poses.
//
// Per pushed frame (a pose: one frame of channel values of `skeleton`, joint rotations plus the
// root's translation):
//   1. the rolling-window cartoon filter on the joint rotations (quaternion log, continuous over
//      time) and on the translation channels (filter::StreamingMotionFilter), lookahead L;
//   2. forward kinematics of the input pose (p) and of the filtered pose (p̃);
//   3. the constraints of stretch_params.hpp, all from the motion: the end effectors' original
//      trajectories through the same cartoon filter in position space (a second rolling window
//      in lockstep with the first), elongation along the bone from the joint's speed in p̃, and
//      the operator's edits by source frame index;
//   4. the skeletal Laplacian solve (StretchSolver; root held at p̃_root by default) → p̂;
//   5. optionally `smooth_iterations` passes of the [1/4 1/2 1/4] temporal smoothing, streamed
//      as a cascade (one frame of delay per pass, the first and last frames kept, as the batch
//      temporal_smooth()).
// A frame comes out when frame t + lookahead_frames() is in; drain() emits the rest at the end of
// a stream (the filter's reflected boundary).
#include "core/filter/motion_filter.hpp"
#include "core/motion/skeleton.hpp"
#include "core/stretch/stretch_params.hpp"
#include "core/stretch/stretch_solver.hpp"

#include <Eigen/Geometry>

#include <cstdint>
#include <deque>
#include <memory>
#include <span>
#include <vector>

namespace toonstage::stretch {

struct StylizedFrame {
  std::int64_t frame = -1;       // the frame index given to push()
  std::vector<double> channels;  // the cartoon-filtered pose (the skeleton's channels)
  Eigen::MatrixX3d original;     // p: forward kinematics of the input pose, #joints by 3
  Eigen::MatrixX3d filtered;     // p̃: of the filtered pose
  Eigen::MatrixX3d stretched;    // p̂: the Laplacian solve (then smoothing)
  // Each joint's local rotation in the filtered pose (the rotation its channels give).
  std::vector<Eigen::Quaterniond> rotations;
  int constraints = 0;  // constrained joints of this frame's solve
  bool solved = true;   // false: the solve failed and p̂ = p̃ (counted, never stops the stream)
};

class SkeletalStylizer {
 public:
  // Throws std::invalid_argument (bad filter parameters or rate) or Error (an edit, effector or
  // elongation joint the skeleton lacks; ConfigError with the edits file's line).
  SkeletalStylizer(const motion::Skeleton& skeleton, double rate_hz, StretchParams params = {});
  ~SkeletalStylizer();
  SkeletalStylizer(const SkeletalStylizer&) = delete;
  SkeletalStylizer& operator=(const SkeletalStylizer&) = delete;

  const motion::Skeleton& skeleton() const { return skeleton_; }
  double rate_hz() const { return rate_hz_; }
  const StretchParams& params() const { return params_; }
  // Frames of input needed after a frame before it comes out: the filter's L plus one per
  // smoothing pass.
  int lookahead_frames() const;

  // Adds the pose of source frame `frame` (skeleton().channel_count() values). Returns true and
  // fills `out` when a frame is ready (out.frame says which).
  bool push(std::span<const double> pose, std::int64_t frame, StylizedFrame& out);
  // The same, with each joint's local rotation (the product of its rotation channels in `pose`)
  // given by a caller that has them already (motion::MarkerPoseSolver::local_rotations()), so the
  // angles are not turned back into matrices. One per joint.
  bool push(std::span<const double> pose, std::span<const Eigen::Matrix3d> local_rotations,
            std::int64_t frame, StylizedFrame& out);
  // End of stream: emits the next pending frame (true) until none is left.
  bool drain(StylizedFrame& out);

  // At the next push (a frame boundary). A shorter lookahead skips the frames that would be late
  // (skipped_frames()). Throws as the constructor for bad values; the old ones stay.
  void set_params(const StretchParams& params);
  // New bone offsets for the same joints and channels (a calibration refined while streaming).
  void set_offsets(const motion::Skeleton& skeleton);
  // Forgets the stream; keeps the parameters.
  void reset();

  std::int64_t skipped_frames() const { return skipped_; }
  std::int64_t failed_solves() const { return failed_; }
  std::int64_t factorisations() const { return solver_->factorisations(); }

 private:
  struct Pending {
    std::int64_t frame;
    Eigen::MatrixX3d original;
  };
  struct Smoother;
  struct EditRef {
    int joint;
    std::size_t index;  // into params_.edits
  };
  void configure();
  // The joints the constraint sources of `p` name (throws as set_params()).
  std::vector<int> elongated_joints(const StretchParams& p) const;
  std::vector<EditRef> edit_joints(const StretchParams& p) const;
  bool emit_filtered(StylizedFrame& out);
  void solve(StylizedFrame& f);
  bool take_ready(StylizedFrame& out);

  motion::Skeleton skeleton_;
  double rate_hz_;
  StretchParams params_;
  filter::StreamingMotionFilter motion_filter_;
  filter::StreamingCartoonFilter effector_filter_;
  std::unique_ptr<StretchSolver> solver_;
  std::vector<int> effectors_, elongated_;
  std::vector<EditRef> edits_;
  std::deque<Pending> pending_;  // frames pushed, not yet out of the filter
  std::int64_t pushed_ = 0;
  std::int64_t skipped_ = 0, failed_ = 0;
  // Scratch and per-stream state.
  std::vector<double> filtered_channels_, effector_in_, effector_out_;
  std::vector<Eigen::Matrix3d> input_rotations_, filtered_rotations_;
  std::vector<Eigen::Affine3d> global_;
  Eigen::MatrixX3d previous_filtered_;
  bool have_previous_ = false;
  std::vector<Eigen::Vector3d> wq_;
  std::vector<double> ws_;
  ConstraintSet set_;
  Eigen::MatrixX3d targets_;
  std::unique_ptr<Smoother> smoother_;
  std::deque<StylizedFrame> ready_;
};

}  // namespace toonstage::stretch
