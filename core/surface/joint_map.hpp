#pragma once
// Which joint of a character's rig each joint of the pose skeleton drives.
//
// A joint map is a list of (pose joint name -> rig joint name) pairs. It comes from a YAML file
// (a mapping: `Hips: pelvis`, `LeftUpLeg: thigh_l`, ...), from the config's inline mapping, or is
// built in: `cmu` (the CMU/BVH names onto a rig of the same names) and `mixamo` (the CMU/BVH names
// onto Adobe Mixamo's `mixamorig:*` rigs, any `mixamorigN:` namespace). `auto` (the default) is
// same-name matching, then the Mixamo map for the rig joints it left. Rig joints no pair names
// follow their parent (PositionRetarget places them at their rest offset).
//
// A user's map is strict (a name that is in neither skeleton is an error naming the file and the
// name); a built-in map uses only the pairs whose both names exist.
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "core/motion/skeleton.hpp"

namespace toonstage::surface {

struct JointMap {
  std::string source;       // where it came from: a file, "config character.joint_map", a built-in
  bool strict = true;       // every name must exist (a user's map); false for the built-ins
  bool same_names = false;  // first every pose joint drives the rig joint of its own name (auto)
  std::vector<std::pair<std::string, std::string>> pairs;  // pose name -> rig name
  // Names whose line in the file is known (for errors), parallel to pairs; 0 = unknown.
  std::vector<std::size_t> lines;
};

// The built-in map names: "auto", "cmu", "mixamo".
bool is_builtin_joint_map(const std::string& name);
// Throws std::invalid_argument for a name that is not built in.
JointMap builtin_joint_map(const std::string& name);
// A YAML mapping of pose joint names to rig joint names. Throws ParseError (file, line) on
// anything else (not a mapping, a non-string value, a pose or rig name given twice).
JointMap read_joint_map(const std::filesystem::path& path);
JointMap parse_joint_map(const std::string& yaml_text, const std::string& source);
// "auto" / "cmu" / "mixamo", else a file.
JointMap load_joint_map(const std::string& name_or_file);

// What the map does on two skeletons.
struct JointBinding {
  // Per pose joint (pose skeleton order): the rig joint's name it drives, or "" (none). Hand this
  // to PositionRetarget as the source names.
  std::vector<std::string> pose_as_rig_names;
  int mapped = 0;                     // rig joints driven by a pose joint
  std::vector<std::string> unmapped;  // rig joints (not end sites) that follow their parent
};

// Resolves `map` for these skeletons. Throws ParseError naming map.source (and the line) for a
// strict map's unknown pose or rig name, and when no rig joint is driven at all.
// `rig_source` names the character in that message.
JointBinding bind_joints(const JointMap& map, const std::vector<std::string>& pose_names,
                         const motion::Skeleton& rig,
                         const std::string& rig_source = "the character");

// Renames the clip's joints to the rig names they drive (unmapped ones get a name no rig joint
// has), so that name-based retargeting (retarget.hpp) follows the map.
void rename_to_rig(motion::Skeleton& pose, const JointBinding& binding);

}  // namespace toonstage::surface
