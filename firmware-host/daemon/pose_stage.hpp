#pragma once
// The pose path's stages (solve → stylize → output) behind one small interface, so the pipeline
// only wires them, owns the thread and times each one; the algorithms live in core/ and in the
// stage files (pose_solve_stage, stylize_stage, pose_output_stage).
//
// A frame flows through by shared pointer; a stage may hold frames back (the cartoon filter's
// rolling window) and hands 0..n frames on per push. Everything here runs on the pose thread.
#include <Eigen/Core>

#include <functional>
#include <memory>
#include <vector>

#include "core/stage/frames.hpp"
#include "core/stretch/skeletal_stylizer.hpp"

namespace toonstage::host {

// What flows down the pose path. Each stage owns the frame while it works on it.
struct PipelineFrame {
  std::uint64_t index = 0;  // the source's frame index (a clip's frame, the hub's counter)
  stage::Stamps stamps;
  std::shared_ptr<const stage::MarkerFrame> markers;
  std::vector<double> pose;  // the captured pose: channels of the pose skeleton
  // Its joints' local rotations when the solve has them (the marker pose solve), else empty.
  std::vector<Eigen::Matrix3d> local_rotations;
  stretch::StylizedFrame stylized;    // filtered + stretched (the stylize stage)
  std::vector<double> take_channels;  // BVH channels of the stretchable take skeleton
  double lookahead_s = 0;
  // Host receipt of the marker frame whose arrival let the filter emit this one (frame n+L);
  // 0 at the end of a stream, where the filter drains without one.
  stage::Nanos released_by_receipt = 0;
};
using FramePtr = std::shared_ptr<PipelineFrame>;

class PoseStage {
 public:
  using Emit = std::function<void(FramePtr)>;
  virtual ~PoseStage() = default;
  virtual const char* name() const = 0;
  // Takes one frame; calls `emit` for each frame it hands on.
  virtual void push(FramePtr frame, const Emit& emit) = 0;
  // End of a finite stream: hands on what it holds.
  virtual void drain(const Emit& /*emit*/) {}
  // The source's frame counter started over (a replugged hub): forget the old stream.
  virtual void reset() {}
};

// The non-end joints of a skeleton, in order: what the pose messages (SSE, OSC, VMC) carry.
struct PoseJoints {
  std::vector<int> joints;         // skeleton indices
  std::vector<std::string> names;  // unique names
  std::vector<int> parents;        // index into `joints`, −1 for the root
};
PoseJoints pose_joints(const motion::Skeleton& skeleton);

}  // namespace toonstage::host
