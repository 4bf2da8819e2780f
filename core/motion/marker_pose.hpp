#pragma once
// Markers to a full skeleton pose: a rotation for every joint (the input of the §3 stylizer).
//
// MarkerSolver (marker_set.hpp) gives each joint's position (centroid or rigid fit, with its
// occlusion handling: partial, held, missing). This turns those positions and the markers into
// one frame of a rotation skeleton:
// - the pose skeleton is the set's hierarchy with root channels Xposition Yposition Zposition
//   Zrotation Yrotation Xrotation and Zrotation Yrotation Xrotation on every other joint (the CMU
//   cgspeed convention, so a take's BVH opens like a CMU file); its OFFSETs are the rest bones;
// - rest pose: the set's hierarchy offsets (marker_set.hpp) when it gives them; otherwise each
//   joint's rest frame is the world at the first frame it and its children are solved (the
//   performer's calibration pose at the start of the take);
// - bone lengths: the median of the first `calibration_frames` frames in which both ends are
//   solved (the take's first second at 120 Hz), then frozen; until a bone has a sample, its rest
//   offset (zero without one). calibration_version() changes whenever an offset does;
// - per frame, a per-segment rigid fit (weighted Kabsch) of the joint's rest vectors — towards
//   each solved child and towards each of its own visible markers — to the observed ones gives
//   the joint's global rotation. With a single usable vector the joint keeps its previous local
//   twist and swings by the shortest arc; with none (occluded, or a leaf without markers) it
//   holds its previous local rotation. So an occlusion never flings a limb: the segment keeps its
//   last rotation relative to its parent and its length.
// Why a per-segment fit and not a least-squares IK over the whole chain: each joint's markers and
// children are measured directly, so the fit is closed-form (a 3x3 SVD per joint, ~1 µs for 31
// joints), has no iterations or local minima, and an error stays in its segment.
// The root's translation is its solved position.
#include "core/motion/marker_set.hpp"
#include "core/motion/skeleton.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <span>
#include <vector>

namespace toonstage::motion {

struct MarkerPoseOptions {
  int calibration_frames = 120;  // samples per bone length (median), then frozen; >= 1
};

class MarkerPoseSolver {
 public:
  // `binding` is the set bound to skeleton_from_hierarchy(set) with its units; positions passed
  // to solve() are in the binding's units. Throws Error when the set has no hierarchy.
  MarkerPoseSolver(const MarkerSet& set, const MarkerBinding& binding,
                   MarkerPoseOptions options = {});

  // The rotation skeleton of the poses (joint order of the set's hierarchy).
  const Skeleton& skeleton() const { return skeleton_; }
  std::uint64_t calibration_version() const { return calibration_version_; }
  bool calibrated() const { return calibrated_; }

  // One frame: the markers and valid flags given to MarkerSolver::solve, and its solution.
  // Writes skeleton().channel_count() values into `pose`.
  void solve(const Eigen::MatrixX3d& markers, std::span<const std::uint8_t> valid,
             const JointSolution& solution, std::span<double> pose);
  // Each joint's local rotation in the last solve() (what its pose channels give), for
  // SkeletalStylizer::push(pose, rotations, ...), which then need not rebuild them from the angles.
  std::span<const Eigen::Matrix3d> local_rotations() const { return local_; }
  void reset();

 private:
  struct Vector {
    Eigen::Vector3d rest, observed;
  };
  Eigen::Matrix3d fit(int joint, const std::vector<Vector>& v, const Eigen::Matrix3d& predicted);
  void calibrate(const JointSolution& solution);

  const MarkerBinding& binding_;
  MarkerPoseOptions options_;
  Skeleton skeleton_;
  bool set_rest_ = false;                        // the set gives the rest pose
  std::vector<Eigen::Vector3d> rest_direction_;  // per joint: unit rest bone (zero: none yet)
  std::vector<std::vector<double>> length_samples_;
  std::vector<bool> length_frozen_;
  std::vector<std::vector<int>> markers_of_;               // per joint: binding marker indices
  std::vector<std::vector<Eigen::Vector3d>> marker_rest_;  // per joint, per marker: rest vector
  std::vector<std::vector<bool>> marker_rest_known_;
  std::vector<Eigen::Matrix3d> global_, local_;  // this frame's / the previous frame's
  std::vector<Eigen::Vector3d> euler_;           // previous frame's angles (continuity)
  bool have_previous_ = false;
  bool calibrated_ = false;
  std::uint64_t calibration_version_ = 0;
  std::vector<Vector> scratch_;
};

// True for joint states whose position was measured this frame (solved or partial).
bool measured(JointState s);

}  // namespace toonstage::motion
