#include "core/stretch/skeletal_stylizer.hpp"

#include "core/common/error.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace toonstage::stretch {

namespace {

std::vector<int> resolve(const motion::Skeleton& s, const std::vector<std::string>& names,
                         const char* what) {
  if (names.empty()) return end_effectors(s);
  std::vector<int> out;
  for (const auto& n : names) {
    const int j = s.find(n);
    if (j < 0) throw Error(std::string(what) + ": no joint '" + n + "' in the skeleton");
    out.push_back(j);
  }
  return out;
}

}  // namespace

// The streamed form of temporal_smooth(): pass k gets pass k−1's output; each pass emits frame t
// when t+1 is in, and keeps the first and the last frame of the stream.
struct SkeletalStylizer::Smoother {
  struct Pass {
    Eigen::MatrixX3d previous;       // the pass's input at t−1
    std::deque<StylizedFrame> held;  // at most one frame: t, waiting for t+1
    std::int64_t seen = 0;
  };
  std::vector<Pass> passes;

  explicit Smoother(int iterations) : passes(static_cast<std::size_t>(std::max(0, iterations))) {}

  // Feeds `f` into pass k and what comes out into the next passes; finished frames go to `out`.
  void push(std::size_t k, StylizedFrame f, std::deque<StylizedFrame>& out) {
    if (k == passes.size()) {
      out.push_back(std::move(f));
      return;
    }
    Pass& p = passes[k];
    if (p.seen++ == 0) {  // the first frame passes unchanged
      p.previous = f.stretched;
      push(k + 1, std::move(f), out);
      return;
    }
    if (p.held.empty()) {
      p.held.push_back(std::move(f));
      return;
    }
    StylizedFrame t = std::move(p.held.front());
    p.held.pop_front();
    const Eigen::MatrixX3d input = t.stretched;
    t.stretched = 0.25 * p.previous + 0.5 * input + 0.25 * f.stretched;
    p.previous = input;
    p.held.push_back(std::move(f));
    push(k + 1, std::move(t), out);
  }

  // End of stream: the last frame of each pass passes unchanged.
  void drain(std::deque<StylizedFrame>& out) {
    for (std::size_t k = 0; k < passes.size(); ++k) {
      while (!passes[k].held.empty()) {
        StylizedFrame t = std::move(passes[k].held.front());
        passes[k].held.pop_front();
        push(k + 1, std::move(t), out);
      }
    }
  }
};

SkeletalStylizer::SkeletalStylizer(const motion::Skeleton& skeleton, double rate_hz,
                                   StretchParams params)
    : skeleton_(skeleton),
      rate_hz_(rate_hz),
      params_(std::move(params)),
      motion_filter_(skeleton, rate_hz, params_.filter),
      effector_filter_(1, rate_hz, params_.filter) {
  configure();
}

SkeletalStylizer::~SkeletalStylizer() = default;

void SkeletalStylizer::configure() {
  filter::validate(params_.filter, rate_hz_);
  if (params_.smooth_iterations < 0 || params_.smooth_iterations > 1000)
    throw std::invalid_argument("smooth_iterations must be in [0, 1000]");
  if (!(params_.effectors.weight >= 0.0) || !std::isfinite(params_.effectors.weight))
    throw std::invalid_argument("effector weight must be >= 0 (0: no effector targets)");
  if (!(params_.elongation.weight > 0.0) || !std::isfinite(params_.elongation.weight) ||
      !(params_.elongation.gain >= 0.0) || !(params_.elongation.clamp >= 0.0))
    throw std::invalid_argument("elongation gain, clamp must be >= 0 and weight > 0");
  effectors_ = params_.effectors.enabled ? resolve(skeleton_, params_.effectors.joints, "effectors")
                                         : std::vector<int>{};
  elongated_ = elongated_joints(params_);
  edits_ = edit_joints(params_);
  SolverOptions so;
  so.fix_root = params_.fix_root;
  solver_ = std::make_unique<StretchSolver>(skeleton_, so);
  const int n = skeleton_.size();
  effector_filter_ = filter::StreamingCartoonFilter(
      std::max<int>(1, 3 * static_cast<int>(effectors_.size())), rate_hz_, params_.filter);
  effector_in_.assign(static_cast<std::size_t>(effector_filter_.channels()), 0.0);
  effector_out_.assign(effector_in_.size(), 0.0);
  filtered_channels_.assign(static_cast<std::size_t>(skeleton_.channel_count()), 0.0);
  filtered_rotations_.assign(static_cast<std::size_t>(n), Eigen::Matrix3d::Identity());
  wq_.assign(static_cast<std::size_t>(n), Eigen::Vector3d::Zero());
  ws_.assign(static_cast<std::size_t>(n), 0.0);
  smoother_ = std::make_unique<Smoother>(params_.smooth_iterations);
}

std::vector<int> SkeletalStylizer::elongated_joints(const StretchParams& p) const {
  if (!p.elongation.enabled || p.elongation.gain <= 0.0) return {};
  std::vector<int> out = resolve(skeleton_, p.elongation.joints, "elongation");
  for (int j : out)
    if (skeleton_.joint(j).parent < 0) throw Error("elongation: the root has no bone");
  return out;
}

std::vector<SkeletalStylizer::EditRef> SkeletalStylizer::edit_joints(const StretchParams& p) const {
  std::vector<EditRef> out;
  for (std::size_t i = 0; i < p.edits.size(); ++i) {
    const JointEdit& e = p.edits[i];
    const int j = skeleton_.find(e.joint);
    if (j < 0)
      throw ConfigError(e.file, e.line, "joint", "no joint '" + e.joint + "' in the skeleton");
    out.push_back({j, i});
  }
  return out;
}

int SkeletalStylizer::lookahead_frames() const {
  return motion_filter_.lookahead_frames() + params_.smooth_iterations;
}

void SkeletalStylizer::set_params(const StretchParams& params) {
  const bool same_shape = params.effectors.enabled == params_.effectors.enabled &&
                          params.effectors.joints == params_.effectors.joints &&
                          params.smooth_iterations == params_.smooth_iterations &&
                          params.fix_root == params_.fix_root;
  if (same_shape) {
    // Only values changed: the rolling windows keep their history (a frame boundary).
    filter::validate(params.filter, rate_hz_);
    if (!(params.effectors.weight >= 0.0) || !(params.elongation.weight > 0.0) ||
        !(params.elongation.gain >= 0.0) || !(params.elongation.clamp >= 0.0))
      throw std::invalid_argument("stretch weights must be > 0, gain and clamp >= 0");
    std::vector<int> elongated = elongated_joints(params);
    std::vector<EditRef> edits = edit_joints(params);
    params_ = params;
    elongated_ = std::move(elongated);
    edits_ = std::move(edits);
    motion_filter_.set_params(params_.filter);
    effector_filter_.set_params(params_.filter);
    return;
  }
  // The constraint layout or the smoothing cascade changed: start the windows afresh.
  const StretchParams old = params_;
  params_ = params;
  try {
    configure();
  } catch (...) {
    params_ = old;
    configure();
    throw;
  }
  motion_filter_.set_params(params_.filter);
  motion_filter_.reset();
  pending_.clear();
  ready_.clear();
  have_previous_ = false;
}

void SkeletalStylizer::set_offsets(const motion::Skeleton& skeleton) {
  if (skeleton.size() != skeleton_.size() || skeleton.channel_count() != skeleton_.channel_count())
    throw std::invalid_argument("set_offsets: another skeleton");
  for (int j = 0; j < skeleton_.size(); ++j) skeleton_.joint(j).offset = skeleton.joint(j).offset;
}

void SkeletalStylizer::reset() {
  motion_filter_.reset();
  effector_filter_.reset();
  pending_.clear();
  ready_.clear();
  have_previous_ = false;
  smoother_ = std::make_unique<Smoother>(params_.smooth_iterations);
}

bool SkeletalStylizer::take_ready(StylizedFrame& out) {
  if (ready_.empty()) return false;
  out = std::move(ready_.front());
  ready_.pop_front();
  return true;
}

bool SkeletalStylizer::push(std::span<const double> pose, std::int64_t frame, StylizedFrame& out) {
  if (pose.size() != static_cast<std::size_t>(skeleton_.channel_count()))
    throw std::invalid_argument("stylizer: pose has the wrong number of channels");
  // The angles become matrices once, for both the FK of p and the filter's quaternions.
  motion::local_rotations(skeleton_, pose, input_rotations_);
  return push(pose, input_rotations_, frame, out);
}

bool SkeletalStylizer::push(std::span<const double> pose,
                            std::span<const Eigen::Matrix3d> local_rotations, std::int64_t frame,
                            StylizedFrame& out) {
  if (pose.size() != static_cast<std::size_t>(skeleton_.channel_count()))
    throw std::invalid_argument("stylizer: pose has the wrong number of channels");
  if (local_rotations.size() != static_cast<std::size_t>(skeleton_.size()))
    throw std::invalid_argument("stylizer: one local rotation per joint");
  // Scratch reused: no allocation.
  motion::forward_kinematics(skeleton_, pose, local_rotations, global_);
  Pending p{frame, Eigen::MatrixX3d(skeleton_.size(), 3)};
  for (int j = 0; j < skeleton_.size(); ++j)
    p.original.row(j) = global_[static_cast<std::size_t>(j)].translation().transpose();
  for (std::size_t k = 0; k < effectors_.size(); ++k)
    for (int a = 0; a < 3; ++a)
      effector_in_[3 * k + static_cast<std::size_t>(a)] = p.original(effectors_[k], a);
  pending_.push_back(std::move(p));
  ++pushed_;
  const bool ready =
      motion_filter_.push(pose, local_rotations, filtered_channels_, filtered_rotations_);
  const bool eff_ready = effector_filter_.push(effector_in_, effector_out_);
  if (ready != eff_ready ||
      (ready && motion_filter_.output_frame() != effector_filter_.output_frame()))
    throw std::logic_error("stylizer: the rotation and effector windows fell out of step");
  if (ready) {
    StylizedFrame f;
    if (emit_filtered(f)) smoother_->push(0, std::move(f), ready_);
  }
  return take_ready(out);
}

bool SkeletalStylizer::drain(StylizedFrame& out) {
  if (take_ready(out)) return true;
  while (motion_filter_.drain(filtered_channels_, filtered_rotations_)) {
    if (!effector_filter_.drain(effector_out_))
      throw std::logic_error("stylizer: the effector window ended early");
    StylizedFrame f;
    if (emit_filtered(f)) {
      smoother_->push(0, std::move(f), ready_);
      if (take_ready(out)) return true;
    }
  }
  smoother_->drain(ready_);
  return take_ready(out);
}

// The filter emitted frame motion_filter_.output_frame(): pair it with its input and solve.
bool SkeletalStylizer::emit_filtered(StylizedFrame& f) {
  const std::int64_t out_index = motion_filter_.output_frame();
  // Frames the filter skipped (a shorter lookahead after a parameter change) leave the window.
  while (!pending_.empty() && pushed_ - static_cast<std::int64_t>(pending_.size()) < out_index) {
    pending_.pop_front();
    ++skipped_;
    have_previous_ = false;
  }
  if (pending_.empty()) return false;
  Pending p = std::move(pending_.front());
  pending_.pop_front();
  f.frame = p.frame;
  f.original = std::move(p.original);
  f.channels = filtered_channels_;
  // The filter's own rotations (the matrices its quaternions give), not the angles again.
  motion::forward_kinematics(skeleton_, f.channels, filtered_rotations_, global_);
  const int n = skeleton_.size();
  f.filtered.resize(n, 3);
  f.rotations.resize(static_cast<std::size_t>(n));
  for (int j = 0; j < n; ++j) {
    const auto ju = static_cast<std::size_t>(j);
    f.filtered.row(j) = global_[ju].translation().transpose();
    f.rotations[ju] = Eigen::Quaterniond(filtered_rotations_[ju]);
  }
  solve(f);
  return true;
}

void SkeletalStylizer::solve(StylizedFrame& f) {
  const Eigen::MatrixX3d& pf = f.filtered;
  std::fill(wq_.begin(), wq_.end(), Eigen::Vector3d::Zero());
  std::fill(ws_.begin(), ws_.end(), 0.0);
  auto add = [&](int j, const Eigen::Vector3d& q, double w) {
    wq_[static_cast<std::size_t>(j)] += w * q;
    ws_[static_cast<std::size_t>(j)] += w;
  };
  for (std::size_t k = 0; params_.effectors.weight > 0.0 && k < effectors_.size(); ++k) {
    const Eigen::Vector3d q(effector_out_[3 * k], effector_out_[3 * k + 1],
                            effector_out_[3 * k + 2]);
    add(effectors_[k], q, params_.effectors.weight);
  }
  for (int j : elongated_) {
    const int p = skeleton_.joint(j).parent;
    const Eigen::Vector3d bone = (pf.row(j) - pf.row(p)).transpose();
    const double len = bone.norm();
    if (len < 1e-12) continue;
    // The limb's own speed: relative to the root, so a travelling body (a walk, a jump's
    // flight) does not stretch every bone alike.
    const double speed =
        have_previous_
            ? ((pf.row(j) - pf.row(0)) - (previous_filtered_.row(j) - previous_filtered_.row(0)))
                      .norm() *
                  rate_hz_
            : 0.0;
    const double e = std::min(params_.elongation.gain * speed / len, params_.elongation.clamp);
    add(j, pf.row(p).transpose() + (1.0 + e) * bone, params_.elongation.weight);
  }
  for (const auto& er : edits_) {
    const JointEdit& e = params_.edits[er.index];
    if (f.frame < e.first_frame || (e.last_frame >= 0 && f.frame > e.last_frame)) continue;
    add(er.joint, e.absolute ? e.value : Eigen::Vector3d(pf.row(er.joint).transpose() + e.value),
        e.weight);
  }
  previous_filtered_ = pf;
  have_previous_ = true;
  set_.joints.clear();
  set_.weights.clear();
  for (int j = 0; j < skeleton_.size(); ++j) {
    if (ws_[static_cast<std::size_t>(j)] > 0.0) {
      set_.joints.push_back(j);
      set_.weights.push_back(ws_[static_cast<std::size_t>(j)]);
    }
  }
  targets_.resize(static_cast<Eigen::Index>(set_.joints.size()), 3);
  for (std::size_t i = 0; i < set_.joints.size(); ++i) {
    const auto ju = static_cast<std::size_t>(set_.joints[i]);
    targets_.row(static_cast<Eigen::Index>(i)) = (wq_[ju] / ws_[ju]).transpose();
  }
  f.constraints = static_cast<int>(set_.joints.size());
  SolveStatus st = solver_->set_constraints(set_);
  if (st.ok()) st = solver_->solve(pf, targets_, f.stretched);
  f.solved = st.ok();
  if (!f.solved) {
    f.stretched = pf;  // never stop the stream on one bad frame
    ++failed_;
  }
}

}  // namespace toonstage::stretch
