#pragma once
// The skeletal squash-and-stretch of a whole clip (§3.2): cartoon-filter the motion into the
// pre-animated pose p̃, gather the frame's constraints from the combinable sources, solve the
// stretched joint positions p̂, optionally smooth them over time, and report statistics.
//
// Constraint sources (a joint named by several sources gets the weight-averaged target with the
// summed weight, which is the same least-squares problem):
// - edits: a YAML file of explicit joint targets,
//     edits:
//       - {joint: LeftHand, frames: [10, 80], offset: [0, 3.5, 0], weight: 2}
//       - {joint: Head, frames: [0, 40], target: [1.0, 20.0, 3.0]}
//   `offset` is added to the joint's pre-animated position, `target` is absolute; frames are an
//   inclusive range (default: all), weight defaults to 1; skeleton units.
// - automatic elongation along the bone, driven by the motion: for joint j with parent p,
//   e = min(gain·|v_j|/|bone|, clamp) with v_j the joint's speed in the pre-animated pose, and
//   the target p̃_p + (1 + e)·(p̃_j − p̃_p): fast limbs stretch, clamp bounds it.
// - cartoon-filtered end-effector trajectories: the end effectors' original positions through
//   the cartoon filter in position space; rotations alone keep bone lengths, these targets pull
//   the chains longer on anticipation and follow-through.
#include "core/filter/cartoon_filter.hpp"
#include "core/motion/c3d.hpp"
#include "core/motion/marker_set.hpp"
#include "core/motion/skeleton.hpp"
#include "core/stretch/stretch_solver.hpp"

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace toonstage::stretch {

struct JointEdit {
  std::string joint;
  int first_frame = 0;
  int last_frame = -1;  // inclusive; −1 = to the end
  bool absolute = false;
  Eigen::Vector3d value = Eigen::Vector3d::Zero();
  double weight = 1.0;
  std::string file;  // where it came from, for errors
  std::size_t line = 0;
};

// Throws ConfigError (file, line, key) on malformed input.
std::vector<JointEdit> parse_edits(std::string_view yaml, const std::string& name);
std::vector<JointEdit> load_edits(const std::filesystem::path& path);

struct ElongationParams {
  bool enabled = false;
  double gain = 0.05;  // seconds: e = gain·speed/bone length
  double clamp = 0.5;  // max relative elongation
  double weight = 1.0;
  std::vector<std::string> joints;  // empty: the end effectors
};

struct EffectorParams {
  bool enabled = true;
  double weight = 1.0;
  std::vector<std::string> joints;  // empty: the end effectors
};

struct StretchParams {
  filter::CartoonFilterParams filter;
  EffectorParams effectors;
  ElongationParams elongation;
  std::vector<JointEdit> edits;
  int smooth_iterations = 0;  // temporal smoothing post-pass
  bool fix_root = true;
};

struct StretchStats {
  int frames = 0;
  double bone_ratio_min = 1.0;     // stretched / original bone length, over bones and frames
  double bone_ratio_median = 1.0;  // (zero-length bones are skipped)
  double bone_ratio_max = 1.0;
  double residual_rms = 0.0;  // ‖q_l − p̂_l‖ over all constraints and frames
  double residual_max = 0.0;
  double root_drift_max = 0.0;  // max ‖p̂_root − p_root‖ against the original pose
  std::int64_t factorisations = 0;
  int constraint_sets = 0;       // distinct sets met
  double solve_us_median = 0.0;  // per-frame solve time (constraints + solve)
  double solve_us_p99 = 0.0;
};

struct StretchResult {
  std::vector<Eigen::MatrixX3d> original;   // p  per frame, #J by 3
  std::vector<Eigen::MatrixX3d> filtered;   // p̃
  std::vector<Eigen::MatrixX3d> stretched;  // p̂
  StretchStats stats;
};

// End effectors: animated joints with no animated child.
std::vector<int> end_effectors(const motion::Skeleton& skeleton);

// The core: given p and p̃ per frame (any source), build constraints and solve every frame.
StretchResult stretch_positions(const motion::Skeleton& skeleton, double rate_hz,
                                std::vector<Eigen::MatrixX3d> original,
                                std::vector<Eigen::MatrixX3d> filtered,
                                const StretchParams& params);

// A BVH clip: rotations and root translation filtered (filter::filter_motion) for p̃, then
// stretch_positions(). `filtered_clip` (optional) receives the filtered clip, whose rotations
// go into the stretched BVH (motion::stretched_frame).
StretchResult stretch_clip(const motion::MotionClip& clip, const StretchParams& params,
                           motion::MotionClip* filtered_clip = nullptr);

// The stretched result as a BVH clip on motion::stretchable_skeleton(clip.skeleton).
motion::MotionClip stretched_bvh(const motion::MotionClip& filtered_clip,
                                 const StretchResult& result);

// Marker input (a C3D file): markers matched to `set` by label, solved to joints
// (motion::solve_markers), joint positions cartoon-filtered (p̃), then stretch_positions(). The set
// needs a hierarchy (motion::skeleton_from_hierarchy); units are the file's.
struct MarkerStretch {
  motion::Skeleton skeleton;  // the set's hierarchy, position channels
  StretchResult result;
  int matched_labels = 0;     // file labels found in the set
  int held_joint_frames = 0;  // joint-frames with no marker (held or missing)
  double rate = 0.0;
};
MarkerStretch stretch_markers(const motion::C3dFile& file, const motion::MarkerSet& set,
                              const StretchParams& params);

// Positions per frame as a BVH clip on a position-channel skeleton (motion::hierarchy_frame).
motion::MotionClip positions_bvh(const motion::Skeleton& skeleton,
                                 const std::vector<Eigen::MatrixX3d>& positions, double rate_hz);

}  // namespace toonstage::stretch
