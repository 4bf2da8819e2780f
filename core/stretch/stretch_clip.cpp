#include "core/stretch/stretch_clip.hpp"

#include "core/common/error.hpp"
#include "core/motion/bvh.hpp"
#include "core/motion/marker_pose.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <span>

namespace toonstage::stretch {

namespace {

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const auto k =
      static_cast<std::size_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

}  // namespace

namespace {

// The pose of frame t, and the skeleton whose offsets it uses when they changed at t (else null);
// `rotations` may be set to the pose's local rotations when the source has them (else empty).
using PoseOf = std::function<std::span<const double>(int t, const motion::Skeleton** offsets,
                                                     std::span<const Eigen::Matrix3d>* rotations)>;

StretchResult stylize(const motion::MotionClip& clip, const PoseOf& pose_of,
                      const StretchParams& params, motion::MotionClip* filtered_clip) {
  const int frames = clip.frame_count();
  SkeletalStylizer stylizer(clip.skeleton, clip.rate(), params);
  StretchResult r;
  r.stats.frames = frames;
  r.stats.lookahead_frames = stylizer.lookahead_frames();
  r.original.resize(static_cast<std::size_t>(frames));
  r.filtered.resize(r.original.size());
  r.stretched.resize(r.original.size());
  motion::MotionClip f;
  f.skeleton = clip.skeleton;
  f.frame_time = clip.frame_time;
  f.channels.resize(frames, clip.skeleton.channel_count());
  std::vector<double> times;
  times.reserve(static_cast<std::size_t>(frames));
  const std::vector<int> effectors = end_effectors(clip.skeleton);
  double res_sum = 0.0;
  std::int64_t res_count = 0;
  StylizedFrame out;
  auto store = [&] {
    const auto t = static_cast<std::size_t>(out.frame);
    for (std::size_t c = 0; c < out.channels.size(); ++c)
      f.channels(out.frame, static_cast<Eigen::Index>(c)) = out.channels[c];
    r.original[t] = std::move(out.original);
    r.filtered[t] = std::move(out.filtered);
    r.stretched[t] = std::move(out.stretched);
  };
  for (int t = 0; t < frames; ++t) {
    const auto start = std::chrono::steady_clock::now();
    const motion::Skeleton* offsets = nullptr;
    std::span<const Eigen::Matrix3d> rotations;
    const std::span<const double> pose = pose_of(t, &offsets, &rotations);
    if (offsets) stylizer.set_offsets(*offsets);
    const bool ready =
        rotations.empty() ? stylizer.push(pose, t, out) : stylizer.push(pose, rotations, t, out);
    times.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start)
            .count());
    if (ready) store();
  }
  while (stylizer.drain(out)) store();

  // Statistics: bone lengths of p̂ against p, the root, and how far the effectors are from
  // their cartoon-filtered targets (recomputed here in batch: the same filter over the clip).
  Eigen::MatrixXd traj(frames, 3 * static_cast<int>(effectors.size()));
  for (int t = 0; t < frames; ++t)
    for (std::size_t k = 0; k < effectors.size(); ++k)
      traj.block<1, 3>(t, 3 * static_cast<int>(k)) =
          r.original[static_cast<std::size_t>(t)].row(effectors[k]);
  const Eigen::MatrixXd targets = params.effectors.enabled && !effectors.empty() && frames > 0
                                      ? filter::cartoon_filter(traj, clip.rate(), params.filter)
                                      : Eigen::MatrixXd();
  std::vector<double> ratios;
  const auto bones = clip.skeleton.bones();
  for (int t = 0; t < frames; ++t) {
    const auto tu = static_cast<std::size_t>(t);
    for (const auto& [a, b] : bones) {
      const double l0 = (r.original[tu].row(a) - r.original[tu].row(b)).norm();
      if (l0 < 1e-9) continue;
      ratios.push_back((r.stretched[tu].row(a) - r.stretched[tu].row(b)).norm() / l0);
    }
    r.stats.root_drift_max =
        std::max(r.stats.root_drift_max, (r.stretched[tu].row(0) - r.original[tu].row(0)).norm());
    if (targets.size() > 0) {
      for (std::size_t k = 0; k < effectors.size(); ++k) {
        const double d =
            (targets.block<1, 3>(t, 3 * static_cast<int>(k)) - r.stretched[tu].row(effectors[k]))
                .norm();
        res_sum += d * d;
        ++res_count;
        r.stats.residual_max = std::max(r.stats.residual_max, d);
      }
    }
  }
  if (!ratios.empty()) {
    r.stats.bone_ratio_min = *std::min_element(ratios.begin(), ratios.end());
    r.stats.bone_ratio_max = *std::max_element(ratios.begin(), ratios.end());
    r.stats.bone_ratio_median = percentile(ratios, 0.5);
  }
  r.stats.residual_rms = res_count ? std::sqrt(res_sum / static_cast<double>(res_count)) : 0.0;
  r.stats.factorisations = stylizer.factorisations();
  r.stats.failed_solves = stylizer.failed_solves();
  r.stats.frame_us_median = percentile(times, 0.5);
  r.stats.frame_us_p99 = percentile(times, 0.99);
  if (filtered_clip) *filtered_clip = std::move(f);
  return r;
}

}  // namespace

StretchResult stretch_clip(const motion::MotionClip& clip, const StretchParams& params,
                           motion::MotionClip* filtered_clip) {
  return stylize(
      clip,
      [&](int t, const motion::Skeleton**, std::span<const Eigen::Matrix3d>*) {
        return clip.frame(t);
      },
      params, filtered_clip);
}

motion::MotionClip stretched_bvh(const motion::MotionClip& filtered_clip, const StretchResult& r) {
  motion::MotionClip out;
  out.skeleton = motion::stretchable_skeleton(filtered_clip.skeleton);
  out.frame_time = filtered_clip.frame_time;
  out.channels.resize(filtered_clip.frame_count(), out.skeleton.channel_count());
  std::vector<double> frame(static_cast<std::size_t>(out.skeleton.channel_count()));
  for (int t = 0; t < filtered_clip.frame_count(); ++t) {
    motion::stretched_frame(filtered_clip.skeleton, filtered_clip.frame(t), out.skeleton,
                            r.stretched[static_cast<std::size_t>(t)], frame);
    for (std::size_t c = 0; c < frame.size(); ++c)
      out.channels(t, static_cast<Eigen::Index>(c)) = frame[c];
  }
  return out;
}

double c3d_metres_per_unit(const std::string& units) {
  if (units == "mm") return 0.001;
  if (units == "cm") return 0.01;
  if (units == "m") return 1.0;
  if (units == "in") return 0.0254;
  throw Error("unsupported C3D POINT:UNITS '" + units + "' (mm, cm, m or in)");
}

MarkerStretch stretch_markers(const motion::C3dFile& c, const motion::MarkerSet& set,
                              const StretchParams& params) {
  if (c.frame_count() == 0) throw Error("stretch: the C3D file has no frames");
  if (!(c.rate > 0.0)) throw Error("stretch: the C3D file has no frame rate");
  filter::validate(params.filter, c.rate);
  MarkerStretch out;
  const motion::Skeleton positions = motion::skeleton_from_hierarchy(set);
  const motion::MarkerBinding b =
      motion::bind_marker_set(set, positions, c3d_metres_per_unit(c.units));
  const std::vector<int> index = motion::match_labels(set, c.labels);
  const motion::MarkerCoverage coverage = motion::marker_coverage(set, index);
  out.matched_labels = coverage.found;
  if (!coverage.usable(set)) {
    throw Error(motion::describe_coverage(set, coverage, c.labels.size()) +
                ". Write a marker set for these labels (the format: config/marker-sets/"
                "cmu-31.yaml) and pass it with --marker-set");
  }
  // The live path's solve, frame by frame: markers -> joint positions -> rotations.
  motion::MarkerSolver solver(b);
  motion::MarkerPoseSolver poser(set, b);
  const auto nm = static_cast<Eigen::Index>(set.markers.size());
  Eigen::MatrixX3d markers(nm, 3);
  std::vector<std::uint8_t> valid(static_cast<std::size_t>(nm));
  motion::JointSolution sol;
  std::vector<double> pose(static_cast<std::size_t>(poser.skeleton().channel_count()), 0.0);
  out.clip.skeleton = poser.skeleton();
  out.clip.frame_time = 1.0 / c.rate;
  out.clip.channels.resize(c.frame_count(), poser.skeleton().channel_count());
  std::uint64_t calibration = poser.calibration_version();
  // Frame by frame as the daemon does: the stylizer takes each refined calibration at the frame
  // it appears (the take's first second).
  auto pose_of = [&](int t, const motion::Skeleton** offsets,
                     std::span<const Eigen::Matrix3d>* rotations) -> std::span<const double> {
    markers.setZero();
    std::fill(valid.begin(), valid.end(), 0);
    for (int k = 0; k < c.point_count(); ++k) {
      const int i = index[static_cast<std::size_t>(k)];
      if (i < 0) continue;
      markers.row(i) = c.point(t, k).transpose();
      valid[static_cast<std::size_t>(i)] = c.valid(t, k) && markers.row(i).allFinite();
    }
    solver.solve(markers, valid, sol);
    poser.solve(markers, valid, sol, pose);
    for (auto st : sol.state) out.held_joint_frames += !motion::measured(st);
    for (std::size_t k = 0; k < pose.size(); ++k)
      out.clip.channels(t, static_cast<Eigen::Index>(k)) = pose[k];
    if (poser.calibration_version() != calibration) {
      calibration = poser.calibration_version();
      *offsets = &poser.skeleton();
    }
    *rotations = poser.local_rotations();  // as the daemon's pose solve stage hands them on
    return pose;
  };
  out.result = stylize(out.clip, pose_of, params, &out.filtered);
  // The clip carries the bone lengths the calibration settled on.
  out.clip.skeleton = poser.skeleton();
  out.filtered.skeleton = poser.skeleton();
  return out;
}

}  // namespace toonstage::stretch
