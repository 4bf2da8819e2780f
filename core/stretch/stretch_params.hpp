#pragma once
// The parameters of the skeletal squash-and-stretch (§3.2), shared by the live stage
// (toonstaged) and the batch driver (`toonstage stretch`): one set of defaults.
//
// Constraint sources (a joint named by several sources gets the weight-averaged target with the
// summed weight, which is the same least-squares problem):
// - cartoon-filtered end-effector trajectories: the end effectors' original positions through
//   the cartoon filter in position space. Rotations alone keep bone lengths; these targets pull
//   the chains shorter on anticipation and longer on follow-through (squash and stretch);
// - automatic elongation along the bone, driven by the motion (§3.2: "bone elongation can also
//   be automatically established along the bone direction"): for joint j with parent p,
//   e = min(gain·|v_j|/|bone|, clamp) with v_j the joint's velocity relative to the root in the
//   pre-animated pose (backward difference of consecutive frames; relative, so a travelling
//   body does not stretch every bone alike), and the target p̃_p + (1 + e)·(p̃_j − p̃_p):
//   fast limbs stretch along themselves, clamp bounds it;
// - edits: a YAML file of explicit joint targets (an operator's edits file),
//     edits:
//       - {joint: LeftHand, frames: [10, 80], offset: [0, 3.5, 0], weight: 2}
//       - {joint: Head, frames: [0, 40], target: [1.0, 20.0, 3.0]}
//   `offset` is added to the joint's pre-animated position, `target` is absolute; frames are an
//   inclusive range of source frame indices (default: all), weight defaults to 1; skeleton units.
#include "core/filter/cartoon_filter.hpp"
#include "core/motion/skeleton.hpp"

#include <Eigen/Core>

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
// An edits file that parse_edits() reads back as `edits` (values to 17 significant digits).
std::string format_edits(const std::vector<JointEdit>& edits);

struct EffectorParams {
  bool enabled = true;
  double weight = 1.0;
  std::vector<std::string> joints;  // empty: the end effectors
};

struct ElongationParams {
  bool enabled = true;
  // Seconds: e = gain·speed/bone length. The default gives the CMU jump a longest bone of
  // about 1.5× at A = 1 (docs/performance.md, "Squash and stretch on the real clips").
  double gain = 0.03;
  double clamp = 0.6;  // max relative elongation
  double weight = 1.0;
  std::vector<std::string> joints;  // empty: the end effectors
};

struct StretchParams {
  filter::CartoonFilterParams filter;
  EffectorParams effectors;
  ElongationParams elongation;
  std::vector<JointEdit> edits;
  int smooth_iterations = 0;  // [1/4 1/2 1/4] passes over time after the solve (+1 frame each)
  bool fix_root = true;
};

// End effectors: animated joints with no animated child.
std::vector<int> end_effectors(const motion::Skeleton& skeleton);

}  // namespace toonstage::stretch
