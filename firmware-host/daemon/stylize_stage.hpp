#pragma once
// The pose path's §3 stage: core's SkeletalStylizer (the one `toonstage stretch` runs) on the
// live stream, its parameters refreshed from the ParamsStore at a frame boundary, and the take's
// BVH channels of each stylized frame.
#include <deque>
#include <memory>
#include <vector>

#include "core/stretch/skeletal_stylizer.hpp"
#include "firmware-host/daemon/params_store.hpp"
#include "firmware-host/daemon/pose_stage.hpp"

namespace toonstage::host {

class StylizeStage final : public PoseStage {
 public:
  // Throws as SkeletalStylizer (an edit naming a joint the skeleton lacks: the edits file's line).
  StylizeStage(const motion::Skeleton& skeleton, double rate_hz, const ParamsStore& params,
               std::vector<stretch::JointEdit> edits);
  const char* name() const override { return "stylize"; }
  void push(FramePtr frame, const Emit& emit) override;
  void drain(const Emit& emit) override;
  void reset() override;

  // Bone offsets refined by the marker calibration.
  void set_offsets(const motion::Skeleton& skeleton) { stylizer_.set_offsets(skeleton); }
  int lookahead_frames() const { return stylizer_.lookahead_frames(); }
  double rate_hz() const { return stylizer_.rate_hz(); }
  const motion::Skeleton& take_skeleton() const { return take_skeleton_; }
  std::uint64_t skipped_frames() const {
    return static_cast<std::uint64_t>(stylizer_.skipped_frames());
  }
  std::uint64_t failed_solves() const {
    return static_cast<std::uint64_t>(stylizer_.failed_solves());
  }
  std::uint64_t rejected_params() const { return rejected_; }
  // The edits in effect: the `stretch.edits` file's, then the operator's (ParamsStore). Safe from
  // any thread (the file's are fixed, the store locks).
  const std::vector<stretch::JointEdit>& file_edits() const { return edits_; }
  std::vector<stretch::JointEdit> edits() const;

 private:
  void refresh_params();
  void hand_on(stretch::StylizedFrame& out, stage::Nanos released_by, const Emit& emit);

  const ParamsStore& params_;
  std::vector<stretch::JointEdit> edits_;
  stretch::SkeletalStylizer stylizer_;
  motion::Skeleton take_skeleton_;  // stretchable_skeleton(skeleton): the take's BVH
  std::uint64_t version_;
  std::deque<FramePtr> pending_;  // pushed, not yet out of the stylizer
  stretch::StylizedFrame out_;
  std::uint64_t rejected_ = 0;
};

}  // namespace toonstage::host
