#pragma once
// Marker sets: which marker sits where on the skeleton, and how joints are solved back from
// markers.
//
// YAML (config/marker-sets/cmu-31.yaml is the default for the CMU cgspeed skeleton):
//
//   name: cmu-31
//   units: m                      # unit of the offsets: m | cm | mm
//   max_gap_frames: 30            # a joint without markers is held, then interpolated in batch
//   markers:                      # label -> joint + offset in the joint's local frame
//     - {label: LFWT, joint: Hips, offset: [0.12, 0.0, 0.10]}
//   joints:                       # joint <- the markers it is solved from
//     - {joint: Hips, markers: [LFWT, RFWT, LBWT, RBWT], fit: rigid}
//     - {joint: LeftLeg, markers: [LKNE, LKNM], weights: [1, 1]}      # fit: centroid (default)
//   hierarchy:                    # optional: joint -> parent, parents first (root: parent ~)
//     - {joint: Hips, parent: ~}
//     - {joint: LHipJoint, parent: Hips, offset: [0, 0, 0]}
//   # offset (optional, all or none): the joint's rest position relative to its parent, in the
//   # set's units, in the rest pose whose joint frames are world-aligned (the frame the marker
//   # offsets are given in). It defines the rest pose of the rotation solve
//   # (core/motion/marker_pose.hpp); bone lengths are calibrated from the take.
//
// The hierarchy lets marker-only input (a C3D file) be solved and written as a skeleton without
// a reference BVH (skeleton_from_hierarchy()).
// Fits. `centroid`: the joint is the weighted centroid of its markers (place them around the
// joint). `rigid`: a weighted least-squares rigid fit (Kabsch) of the markers' offsets to their
// positions gives the joint's position and orientation; needs 3 non-collinear markers.
// Occlusion. When some markers of a joint are missing, the remaining ones are used with the
// offsets they had from the joint at the last fully solved frame (state kPartial). When all are
// missing the joint is held (kHeld) for up to max_gap_frames, then flagged kMissing; the batch
// solver replaces held runs no longer than max_gap_frames that end in a solved frame by linear
// interpolation (kInterpolated).
//
// Errors in the file throw ConfigError with file, line and key (e.g. "markers[3].joint").
#include "core/motion/skeleton.hpp"

#include <Eigen/Core>

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace toonstage::motion {

struct MarkerDef {
  std::string label;
  std::string joint;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // in the set's units, joint-local frame
};

enum class JointFit { kCentroid, kRigid };

struct JointSolveDef {
  std::string joint;
  std::vector<std::string> markers;
  std::vector<double> weights;  // one per marker
  JointFit fit = JointFit::kCentroid;
};

struct MarkerSet {
  std::string name;
  double metres_per_unit = 1.0;  // of the offsets
  int max_gap_frames = 30;
  std::vector<MarkerDef> markers;
  std::vector<JointSolveDef> joints;
  std::vector<std::pair<std::string, std::string>> hierarchy;  // (joint, parent or "")
  // Per hierarchy entry: the rest offset from the parent (set units), or empty when the set
  // gives none (the rest pose is then calibrated from the take).
  std::vector<Eigen::Vector3d> rest_offsets;

  int marker_index(const std::string& label) const;  // -1 when absent
  std::vector<std::string> labels() const;
};

MarkerSet load_marker_set(const std::filesystem::path& path);
MarkerSet parse_marker_set(std::string_view yaml, const std::string& name);
// The default set for the CMU 31-joint skeleton (config/marker-sets/cmu-31.yaml, compiled in).
MarkerSet cmu31_marker_set();

// A skeleton with the set's hierarchy: every joint has position channels only and OFFSET 0, so
// a frame is the joints' positions relative to their parents (see skeleton.hpp). Throws Error when
// the set has no hierarchy.
Skeleton skeleton_from_hierarchy(const MarkerSet& set);
// The frame of such a skeleton that puts its joints at `positions` (#joints by 3, global).
std::vector<double> hierarchy_frame(const Skeleton& skeleton, const Eigen::MatrixX3d& positions);

// Metres per unit of the CMU cgspeed BVH conversion ((1/0.45)·2.54/100).
inline constexpr double kCmuMetresPerUnit = 0.056444;

// A marker set resolved against one skeleton: names to indices, offsets in skeleton units. It
// points at the skeleton, which must outlive it (and MarkerSolver refers to the binding).
struct MarkerBinding {
  const Skeleton* skeleton = nullptr;
  std::vector<int> marker_joint;         // per marker
  std::vector<Eigen::Vector3d> offsets;  // per marker, skeleton units
  struct SolveJoint {
    int joint = -1;
    std::vector<int> markers;
    std::vector<double> weights;
    JointFit fit = JointFit::kCentroid;
  };
  std::vector<SolveJoint> solve;  // joints that have markers
  int max_gap_frames = 30;
  std::vector<std::string> labels;
  double set_to_skeleton = 1.0;  // set units -> skeleton units
};

// `metres_per_skeleton_unit`: 1 for a skeleton in metres, kCmuMetresPerUnit for CMU BVH files.
// Throws toonstage::Error naming the first joint of the set that the skeleton lacks.
MarkerBinding bind_marker_set(const MarkerSet& set, const Skeleton& skeleton,
                              double metres_per_skeleton_unit = 1.0);

// Virtual markers of a pose: #markers by 3, skeleton units (M_joint · offset).
Eigen::MatrixX3d virtual_markers(const MarkerBinding& binding, std::span<const double> frame);

// For each label of a file (e.g. C3D POINT:LABELS), the index in the set, or -1. An exact match
// first, else ignoring a "Subject:" prefix (Vicon Nexus), padding and case; each set marker is
// matched once.
std::vector<int> match_labels(const MarkerSet& set, const std::vector<std::string>& labels);

// How much of a set a source's labels can solve (a centroid joint needs one of its markers, a
// rigid fit three). `index` is match_labels(set, labels).
struct MarkerCoverage {
  int found = 0;                     // set markers among the labels
  int solvable = 0;                  // set joints the labels can solve
  bool root = false;                 // the root among them
  std::vector<std::string> missing;  // set marker labels not among the source's
  // A set made for another lab's labels gives a collapsed figure: refuse it when the root or
  // more than half of the set's joints cannot be solved.
  bool usable(const MarkerSet& set) const {
    return root && solvable * 2 >= static_cast<int>(set.joints.size());
  }
};
MarkerCoverage marker_coverage(const MarkerSet& set, const std::vector<int>& index);
// "the set 'S' solves N of its M joints [, not the root,] from this source: F of its K markers
// are among the source's L labels (missing: A, B, ...)" — for the error that refuses a source.
std::string describe_coverage(const MarkerSet& set, const MarkerCoverage& c,
                              std::size_t source_labels);

enum class JointState : std::uint8_t {
  kSolved,
  kPartial,
  kHeld,
  kInterpolated,
  kMissing,
  kUnsolved
};
const char* to_string(JointState s);

struct JointSolution {
  Eigen::MatrixX3d positions;              // #joints by 3, skeleton units (unsolved joints: 0)
  std::vector<Eigen::Matrix3d> rotations;  // #joints; identity unless a rigid fit gave one
  std::vector<JointState> state;           // #joints (kUnsolved: the set has no markers for it)
};

// Frame-by-frame markers-to-skeleton solve (the live path: holds through gaps).
class MarkerSolver {
 public:
  explicit MarkerSolver(const MarkerBinding& binding);
  // `markers`: #markers by 3 in skeleton units, set order; `valid`: #markers flags.
  void solve(const Eigen::MatrixX3d& markers, std::span<const std::uint8_t> valid,
             JointSolution& out);
  void reset();

 private:
  const MarkerBinding& b_;
  std::vector<std::vector<Eigen::Vector3d>> rel_;  // per solve joint: marker − joint, last full
  std::vector<Eigen::Vector3d> last_pos_;
  std::vector<Eigen::Matrix3d> last_rot_;
  std::vector<int> gap_;
  std::vector<bool> have_;
  // Per-frame scratch, kept so a frame allocates nothing.
  std::vector<Eigen::Vector3d> o_, x_;
  std::vector<double> w_;
  std::vector<std::size_t> present_;
};

// Whole-clip solve with bounded-gap interpolation. markers[t] is #markers by 3, valid[t] flags.
std::vector<JointSolution> solve_markers(const MarkerBinding& binding,
                                         const std::vector<Eigen::MatrixX3d>& markers,
                                         const std::vector<std::vector<std::uint8_t>>& valid);

}  // namespace toonstage::motion
