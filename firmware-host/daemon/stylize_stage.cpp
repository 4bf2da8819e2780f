#include "firmware-host/daemon/stylize_stage.hpp"

#include "core/common/log.hpp"
#include "core/motion/bvh.hpp"

namespace toonstage::host {

StylizeStage::StylizeStage(const motion::Skeleton& skeleton, double rate_hz,
                           const ParamsStore& params, std::vector<stretch::JointEdit> edits)
    : params_(params),
      edits_(std::move(edits)),
      stylizer_(skeleton, rate_hz, stretch_params(params.get(), edits_)),
      take_skeleton_(motion::stretchable_skeleton(skeleton)),
      version_(params.version()) {}

std::vector<stretch::JointEdit> StylizeStage::edits() const {
  std::vector<stretch::JointEdit> all = edits_;
  for (auto& e : params_.live_edits()) all.push_back(std::move(e));
  return all;
}

void StylizeStage::refresh_params() {
  if (params_.version() == version_) return;  // one atomic load per frame
  version_ = params_.version();
  try {
    stylizer_.set_params(stretch_params(params_.get(), edits()));
  } catch (const std::exception& e) {
    ++rejected_;  // the store validated the ranges; keep streaming with the old values
    log::get("pipeline")->error("stylizer parameters refused: {}", e.what());
  }
}

void StylizeStage::push(FramePtr f, const Emit& emit) {
  refresh_params();  // a frame boundary: new parameters start here
  const stage::Nanos receipt = f->stamps.receipt;
  const std::span<const double> pose(f->pose);
  const std::span<const Eigen::Matrix3d> rotations(f->local_rotations);
  const auto index = static_cast<std::int64_t>(f->index);
  pending_.push_back(std::move(f));
  const bool ready = rotations.empty() ? stylizer_.push(pose, index, out_)
                                       : stylizer_.push(pose, rotations, index, out_);
  if (ready) hand_on(out_, receipt, emit);
}

void StylizeStage::drain(const Emit& emit) {
  while (stylizer_.drain(out_)) hand_on(out_, 0, emit);
  pending_.clear();
}

void StylizeStage::reset() {
  stylizer_.reset();
  pending_.clear();
}

void StylizeStage::hand_on(stretch::StylizedFrame& out, stage::Nanos released_by,
                           const Emit& emit) {
  // Frames the stylizer skipped (a shorter lookahead after a parameter change) leave the window.
  while (!pending_.empty() && static_cast<std::int64_t>(pending_.front()->index) < out.frame)
    pending_.pop_front();  // the stylizer counted them (skipped_frames())
  if (pending_.empty() || static_cast<std::int64_t>(pending_.front()->index) != out.frame) return;
  FramePtr f = std::move(pending_.front());
  pending_.pop_front();
  f->stylized = std::move(out);
  f->stamps.filtered = stage::monotonic_now_ns();
  f->released_by_receipt = released_by;
  f->lookahead_s = static_cast<double>(stylizer_.lookahead_frames()) / stylizer_.rate_hz();
  f->take_channels.resize(static_cast<std::size_t>(take_skeleton_.channel_count()));
  motion::stretched_frame(stylizer_.skeleton(), f->stylized.channels, take_skeleton_,
                          f->stylized.stretched, f->take_channels);
  emit(std::move(f));
}

}  // namespace toonstage::host
