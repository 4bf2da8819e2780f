#pragma once
// The cartoon filter applied to skeletal motion (BVH channel frames), without wrap-around
// artefacts.
//
// Each joint's channels are mapped to a continuous signal before filtering and back after:
// - position channels (root translation, or any joint's) are filtered as they are;
// - a joint with three rotation channels about distinct axes is converted to a rotation vector
//   (quaternion log), kept continuous over time: hemisphere-consistent quaternions, and of the
//   equivalent vectors (θ + 2πk)·axis the one nearest the previous frame's. The three components
//   are filtered and mapped back with exp, then to Euler angles in the joint's own channel order,
//   choosing of the two Euler solutions and their 360° shifts the one nearest the input frame's
//   angles (so output curves stay as continuous as the input's, gimbal flips included);
// - other rotation layouts (one or two channels, repeated axes) are unwrapped by ±360° and
//   filtered as angles.
//
// StreamingMotionFilter is the rolling-window form (the live pipeline); filter_motion() runs it
// over a whole clip, so both give the same output.
#include "core/filter/cartoon_filter.hpp"
#include "core/motion/skeleton.hpp"

#include <deque>
#include <span>
#include <vector>

namespace toonstage::filter {

class StreamingMotionFilter {
 public:
  StreamingMotionFilter(const motion::Skeleton& skeleton, double rate_hz,
                        CartoonFilterParams params);

  int lookahead_frames() const { return filter_.lookahead_frames(); }
  const CartoonFilterParams& params() const { return filter_.params(); }

  // `in` and `out` hold skeleton.channel_count() values (one BVH frame).
  bool push(std::span<const double> in, std::span<double> out);
  bool drain(std::span<double> out);
  // The same, with each joint's local rotation (motion::local_rotation of the frame) passed in
  // and given out beside the channels: a caller that has the input's rotations (FK, a rigid fit)
  // and needs the output's (FK of the filtered pose) skips two angle-to-matrix passes. One per
  // joint in each span; a joint without rotation channels gets the identity.
  bool push(std::span<const double> in, std::span<const Eigen::Matrix3d> in_rotations,
            std::span<double> out, std::span<Eigen::Matrix3d> out_rotations);
  bool drain(std::span<double> out, std::span<Eigen::Matrix3d> out_rotations);
  void set_params(const CartoonFilterParams& params) { filter_.set_params(params); }
  void reset();
  std::int64_t output_frame() const { return filter_.output_frame(); }
  std::int64_t skipped_frames() const { return filter_.skipped_frames(); }

 private:
  struct JointMap {
    int first_channel = 0;
    std::vector<int> position;  // channel offsets (within the joint) of position channels
    std::vector<int> rotation;  // channel offsets of rotation channels, in order
    std::vector<int> axes;      // their axes
    bool rotvec = false;        // three distinct rotation axes: rotation-vector path
    int signal = 0;             // first index in the filtered signal
  };
  // in_rotations / out_rotations: empty, or one per joint (see push()).
  void encode(std::span<const double> in, std::span<const Eigen::Matrix3d> in_rotations,
              std::vector<double>& sig);
  void decode(std::span<const double> sig, std::span<const double> reference, std::span<double> out,
              std::span<Eigen::Matrix3d> out_rotations) const;
  bool emit(bool ok, std::span<double> out, std::span<Eigen::Matrix3d> out_rotations);
  void check_sizes(std::size_t in, std::size_t out, std::size_t in_rot, std::size_t out_rot) const;

  motion::Skeleton skeleton_;
  std::vector<JointMap> joints_;
  int signals_ = 0;
  StreamingCartoonFilter filter_;
  // Continuity state of the encoder (previous rotation vector / angle per signal).
  std::vector<double> prev_;
  std::vector<Eigen::Vector4d> prev_quat_;
  bool have_prev_ = false;
  std::vector<double> sig_in_;
  std::vector<double> sig_out_;
  std::deque<std::vector<double>> raw_;  // input frames not yet emitted
  std::int64_t raw_first_ = 0;           // frame index of raw_.front()
};

// The whole clip through StreamingMotionFilter (same output as streaming it).
motion::MotionClip filter_motion(const motion::MotionClip& clip, const CartoonFilterParams& params);

// Euler angles nearest a reference (core/motion/skeleton.hpp).
using motion::euler_nearest;

}  // namespace toonstage::filter
