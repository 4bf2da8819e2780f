#pragma once
// The batch driver of the §3 stylizer (`toonstage stretch`, `toonstage skin --stretch`): every
// frame of a clip through SkeletalStylizer, then the end of stream, plus per-clip statistics.
// The daemon runs the same SkeletalStylizer frame by frame, so a file played through it gives
// these poses.
// - BVH in: the clip's own skeleton and rotations;
// - C3D in: the markers, matched to a marker set by label, solved frame by frame to a rotation
//   skeleton (MarkerSolver + MarkerPoseSolver, as the daemon does), in the file's units.
#include "core/motion/c3d.hpp"
#include "core/motion/marker_set.hpp"
#include "core/motion/skeleton.hpp"
#include "core/stretch/skeletal_stylizer.hpp"
#include "core/stretch/stretch_params.hpp"

#include <string>
#include <vector>

namespace toonstage::stretch {

struct StretchStats {
  int frames = 0;
  double bone_ratio_min = 1.0;     // stretched / original bone length, over bones and frames
  double bone_ratio_median = 1.0;  // (zero-length bones are skipped)
  double bone_ratio_max = 1.0;
  double residual_rms = 0.0;  // ‖q_l − p̂_l‖ over all effector targets and frames
  double residual_max = 0.0;
  double root_drift_max = 0.0;  // max ‖p̂_root − p_root‖ against the original pose
  std::int64_t factorisations = 0;
  std::int64_t failed_solves = 0;
  double frame_us_median = 0.0;  // per-frame stylizer cost (filter + FK + constraints + solve)
  double frame_us_p99 = 0.0;
  int lookahead_frames = 0;
};

struct StretchResult {
  std::vector<Eigen::MatrixX3d> original;   // p  per frame, #J by 3
  std::vector<Eigen::MatrixX3d> filtered;   // p̃
  std::vector<Eigen::MatrixX3d> stretched;  // p̂
  StretchStats stats;
};

// Every frame of `clip` through a SkeletalStylizer with `params`. `filtered_clip` (optional)
// receives the filtered pose, whose rotations go into the stretched BVH.
StretchResult stretch_clip(const motion::MotionClip& clip, const StretchParams& params,
                           motion::MotionClip* filtered_clip = nullptr);

// The stretched result as a BVH clip on motion::stretchable_skeleton(filtered_clip.skeleton):
// position channels on every joint (OFFSET 0) and the filtered rotations.
motion::MotionClip stretched_bvh(const motion::MotionClip& filtered_clip,
                                 const StretchResult& result);

// Marker input (a C3D file): the pose clip solved from the markers, then stretch_clip().
struct MarkerStretch {
  motion::MotionClip clip;      // the solved poses on the set's rotation skeleton, file units
  motion::MotionClip filtered;  // their cartoon-filtered poses
  StretchResult result;
  int matched_labels = 0;     // file labels found in the set
  int held_joint_frames = 0;  // joint-frames without a measurement (held or missing)
};
// Throws Error naming the missing markers when the set cannot solve the file (the daemon
// refuses the same file with the same message).
MarkerStretch stretch_markers(const motion::C3dFile& file, const motion::MarkerSet& set,
                              const StretchParams& params);

// The C3D's POINT:UNITS in metres per unit (mm, cm, m, in); throws Error for others.
double c3d_metres_per_unit(const std::string& units);

}  // namespace toonstage::stretch
