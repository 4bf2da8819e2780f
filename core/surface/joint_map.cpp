#include "core/surface/joint_map.hpp"

#include <yaml-cpp/yaml.h>

#include <cctype>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "core/common/error.hpp"

namespace toonstage::surface {

namespace {

// The CMU cgspeed names (the built-in marker set's, the CMU BVH clips') and the procedural
// performer's (the same).
const char* const kCmuNames[] = {
    "Hips",         "LHipJoint",      "LeftUpLeg",    "LeftLeg",         "LeftFoot",
    "LeftToeBase",  "RHipJoint",      "RightUpLeg",   "RightLeg",        "RightFoot",
    "RightToeBase", "LowerBack",      "Spine",        "Spine1",          "Neck",
    "Neck1",        "Head",           "LeftShoulder", "LeftArm",         "LeftForeArm",
    "LeftHand",     "LeftFingerBase", "LFingers",     "LThumb",          "RightShoulder",
    "RightArm",     "RightForeArm",   "RightHand",    "RightFingerBase", "RFingers",
    "RThumb"};

// CMU -> Mixamo. The CMU back has LowerBack (at the hips), Spine (mid back) and Spine1 (chest);
// Mixamo's Spine sits just above the hips, Spine1 mid back, Spine2 at the chest, so the chest
// and mid back drive Spine2 and Spine1 and Mixamo's Spine follows the hips.
const std::pair<const char*, const char*> kMixamo[] = {
    {"Hips", "Hips"},
    {"LeftUpLeg", "LeftUpLeg"},
    {"LeftLeg", "LeftLeg"},
    {"LeftFoot", "LeftFoot"},
    {"LeftToeBase", "LeftToeBase"},
    {"RightUpLeg", "RightUpLeg"},
    {"RightLeg", "RightLeg"},
    {"RightFoot", "RightFoot"},
    {"RightToeBase", "RightToeBase"},
    {"Spine", "Spine1"},
    {"Spine1", "Spine2"},
    {"Neck", "Neck"},
    {"Head", "Head"},
    {"LeftShoulder", "LeftShoulder"},
    {"LeftArm", "LeftArm"},
    {"LeftForeArm", "LeftForeArm"},
    {"LeftHand", "LeftHand"},
    {"RightShoulder", "RightShoulder"},
    {"RightArm", "RightArm"},
    {"RightForeArm", "RightForeArm"},
    {"RightHand", "RightHand"},
};

// "mixamorig:LeftArm", "mixamorig1:LeftArm", "mixamorig_LeftArm" -> "LeftArm"; others as they are.
std::string strip_namespace(const std::string& name) {
  const std::string prefix = "mixamorig";
  if (name.compare(0, prefix.size(), prefix) != 0) return name;
  std::size_t i = prefix.size();
  while (i < name.size() && std::isdigit(static_cast<unsigned char>(name[i]))) ++i;
  if (i < name.size() && (name[i] == ':' || name[i] == '_')) return name.substr(i + 1);
  return name;
}

[[noreturn]] void fail(const JointMap& map, std::size_t index, const std::string& message) {
  const std::size_t line = index < map.lines.size() ? map.lines[index] : 0;
  if (line > 0) throw ParseError(map.source, ParseError::AtLine{line}, message);
  throw ParseError(map.source, message);
}

}  // namespace

bool is_builtin_joint_map(const std::string& name) {
  return name == "auto" || name == "cmu" || name == "mixamo";
}

JointMap builtin_joint_map(const std::string& name) {
  JointMap m;
  m.source = "built-in joint map '" + name + "'";
  m.strict = false;
  m.same_names = name == "auto";
  if (name == "cmu") {
    for (const char* n : kCmuNames) m.pairs.emplace_back(n, n);
  }
  if (name == "mixamo" || name == "auto") {
    for (const auto& [a, b] : kMixamo) m.pairs.emplace_back(a, b);
  }
  if (m.pairs.empty() && !m.same_names) {
    throw std::invalid_argument("no built-in joint map '" + name + "' (auto, cmu, mixamo)");
  }
  return m;
}

JointMap parse_joint_map(const std::string& text, const std::string& source) {
  JointMap m;
  m.source = source;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ParseError(source, ParseError::AtLine{static_cast<std::size_t>(e.mark.line + 1)},
                     "not YAML: " + e.msg);
  }
  if (!root.IsMap()) {
    throw ParseError(source,
                     "a joint map is a YAML mapping of pose joint names to rig joint names "
                     "(Hips: pelvis)");
  }
  std::set<std::string> pose_seen, rig_seen;
  for (const auto& kv : root) {
    const std::size_t line = static_cast<std::size_t>(kv.first.Mark().line + 1);
    if (!kv.first.IsScalar() || !kv.second.IsScalar()) {
      throw ParseError(source, ParseError::AtLine{line},
                       "each entry is `POSE_JOINT: RIG_JOINT` (two names)");
    }
    const std::string pose = kv.first.Scalar(), rig = kv.second.Scalar();
    if (pose.empty() || rig.empty())
      throw ParseError(source, ParseError::AtLine{line}, "empty joint name");
    if (!pose_seen.insert(pose).second)
      throw ParseError(source, ParseError::AtLine{line}, "pose joint '" + pose + "' mapped twice");
    if (!rig_seen.insert(rig).second) {
      throw ParseError(source, ParseError::AtLine{line},
                       "rig joint '" + rig + "' is driven by two pose joints");
    }
    m.pairs.emplace_back(pose, rig);
    m.lines.push_back(line);
  }
  if (m.pairs.empty()) throw ParseError(source, "the joint map is empty");
  return m;
}

JointMap read_joint_map(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open the joint map " + path.string());
  std::error_code ec;
  if (std::filesystem::file_size(path, ec) > (1u << 20))
    throw ParseError(path.string(), "larger than 1 MiB; not a joint map");
  std::stringstream s;
  s << in.rdbuf();
  return parse_joint_map(s.str(), path.string());
}

JointMap load_joint_map(const std::string& name_or_file) {
  if (is_builtin_joint_map(name_or_file)) return builtin_joint_map(name_or_file);
  return read_joint_map(name_or_file);
}

JointBinding bind_joints(const JointMap& map, const std::vector<std::string>& pose_names,
                         const motion::Skeleton& rig, const std::string& rig_source) {
  JointBinding b;
  b.pose_as_rig_names.assign(pose_names.size(), "");
  std::map<std::string, int> pose_index;
  for (std::size_t i = 0; i < pose_names.size(); ++i)
    pose_index.emplace(pose_names[i], static_cast<int>(i));
  // Rig joints by exact name and (built-ins) by name without a Mixamo namespace.
  std::map<std::string, int> rig_exact, rig_bare;
  for (int j = 0; j < rig.size(); ++j) {
    if (rig.joint(j).is_end_site) continue;
    rig_exact.emplace(rig.joint(j).name, j);
    rig_bare.emplace(strip_namespace(rig.joint(j).name), j);
  }
  std::vector<char> rig_taken(static_cast<std::size_t>(rig.size()), 0);
  if (map.same_names) {
    for (std::size_t i = 0; i < pose_names.size(); ++i) {
      const auto r = rig_exact.find(pose_names[i]);
      if (r == rig_exact.end() || rig_taken[static_cast<std::size_t>(r->second)]) continue;
      b.pose_as_rig_names[i] = pose_names[i];
      rig_taken[static_cast<std::size_t>(r->second)] = 1;
      ++b.mapped;
    }
  }
  for (std::size_t k = 0; k < map.pairs.size(); ++k) {
    const auto& [pose, rig_name] = map.pairs[k];
    const auto p = pose_index.find(pose);
    int j = -1;
    if (const auto r = rig_exact.find(rig_name); r != rig_exact.end()) {
      j = r->second;
    } else if (const auto rb = rig_bare.find(rig_name); !map.strict && rb != rig_bare.end()) {
      j = rb->second;
    }
    const bool rig_known = j >= 0;
    if (map.strict) {
      if (p == pose_index.end()) {
        std::string known;
        for (std::size_t i = 0; i < pose_names.size() && i < 8; ++i)
          known += (i ? ", " : "") + pose_names[i];
        fail(map, k,
             "pose joint '" + pose + "' is not in the pose skeleton (" + known +
                 (pose_names.size() > 8 ? ", ..." : "") + ")");
      }
      if (!rig_known) {
        std::string known;
        for (int j = 0, n = 0; j < rig.size() && n < 8; ++j) {
          if (rig.joint(j).is_end_site) continue;
          known += (n++ ? ", " : "") + rig.joint(j).name;
        }
        fail(map, k,
             "rig joint '" + rig_name + "' is not in the skeleton of " + rig_source + " (" + known +
                 ", ...)");
      }
    }
    if (p == pose_index.end() || !rig_known) continue;
    auto& slot = b.pose_as_rig_names[static_cast<std::size_t>(p->second)];
    // A built-in map's first pair wins (auto: same names before the Mixamo table).
    if (!slot.empty() || rig_taken[static_cast<std::size_t>(j)]) continue;
    slot = rig.joint(j).name;
    rig_taken[static_cast<std::size_t>(j)] = 1;
    ++b.mapped;
  }
  for (int j = 0; j < rig.size(); ++j) {
    if (!rig.joint(j).is_end_site && !rig_taken[static_cast<std::size_t>(j)])
      b.unmapped.push_back(rig.joint(j).name);
  }
  if (b.mapped == 0) {
    std::string rig_names, pose_list;
    for (int j = 0, n = 0; j < rig.size() && n < 6; ++j) {
      if (!rig.joint(j).is_end_site) rig_names += (n++ ? ", " : "") + rig.joint(j).name;
    }
    for (std::size_t i = 0; i < pose_names.size() && i < 6; ++i)
      pose_list += (i ? ", " : "") + pose_names[i];
    throw ParseError(map.source, "drives no joint of the rig of " + rig_source +
                                     " (rig: " + rig_names + ", ...; pose skeleton: " + pose_list +
                                     ", ...): give a joint_map");
  }
  return b;
}

void rename_to_rig(motion::Skeleton& pose, const JointBinding& binding) {
  for (int i = 0; i < pose.size() && i < static_cast<int>(binding.pose_as_rig_names.size()); ++i) {
    const std::string& to = binding.pose_as_rig_names[static_cast<std::size_t>(i)];
    // An unmapped pose joint must match no rig joint.
    pose.joint(i).name = to.empty() ? "\x01unmapped:" + pose.joint(i).name : to;
  }
}

}  // namespace toonstage::surface
