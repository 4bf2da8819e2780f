#include "core/stretch/stretch_params.hpp"

#include "core/common/error.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <sstream>

namespace toonstage::stretch {

namespace {

std::size_t line_of(const YAML::Node& n) {
  return n.Mark().line >= 0 ? static_cast<std::size_t>(n.Mark().line) + 1 : 0;
}

double number(const YAML::Node& n, const std::string& file, const std::string& key) {
  if (!n.IsScalar()) throw ConfigError(file, line_of(n), key, "must be a number");
  try {
    const double v = n.as<double>();
    if (!std::isfinite(v)) throw ConfigError(file, line_of(n), key, "must be finite");
    return v;
  } catch (const YAML::Exception&) {
    throw ConfigError(file, line_of(n), key, "must be a number, found '" + n.Scalar() + "'");
  }
}

}  // namespace

std::vector<JointEdit> parse_edits(std::string_view yaml, const std::string& name) {
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    throw ConfigError(name, e.mark.line >= 0 ? static_cast<std::size_t>(e.mark.line) + 1 : 0, "",
                      e.msg);
  }
  if (!root.IsMap() || !root["edits"]) {
    throw ConfigError(name, line_of(root), "edits", "an edits file has a top-level 'edits' list");
  }
  for (const auto& kv : root) {
    if (kv.first.as<std::string>() != "edits") {
      throw ConfigError(name, line_of(kv.first), kv.first.as<std::string>(), "unknown key");
    }
  }
  const YAML::Node list = root["edits"];
  if (!list.IsSequence()) throw ConfigError(name, line_of(list), "edits", "must be a list");
  std::vector<JointEdit> out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const YAML::Node e = list[i];
    const std::string key = "edits[" + std::to_string(i) + "]";
    if (!e.IsMap()) throw ConfigError(name, line_of(e), key, "must be a mapping");
    JointEdit d;
    d.file = name;
    d.line = line_of(e);
    for (const auto& kv : e) {
      const std::string k = kv.first.as<std::string>();
      if (k != "joint" && k != "frames" && k != "offset" && k != "target" && k != "weight") {
        throw ConfigError(name, line_of(kv.first), key + "." + k, "unknown key");
      }
    }
    if (!e["joint"] || !e["joint"].IsScalar()) {
      throw ConfigError(name, line_of(e), key + ".joint", "missing");
    }
    d.joint = e["joint"].as<std::string>();
    if (const YAML::Node f = e["frames"]) {
      if (!f.IsSequence() || f.size() != 2) {
        throw ConfigError(name, line_of(f), key + ".frames", "must be [first, last]");
      }
      const double a = number(f[0], name, key + ".frames");
      const double b = number(f[1], name, key + ".frames");
      if (a < 0 || b < a || a != std::floor(a) || b != std::floor(b) || b > 1e9) {
        throw ConfigError(name, line_of(f), key + ".frames", "must be integers 0 <= first <= last");
      }
      d.first_frame = static_cast<int>(a);
      d.last_frame = static_cast<int>(b);
    }
    const bool has_offset = static_cast<bool>(e["offset"]);
    const bool has_target = static_cast<bool>(e["target"]);
    if (has_offset == has_target) {
      throw ConfigError(name, line_of(e), key, "needs exactly one of 'offset' or 'target'");
    }
    const YAML::Node v = has_offset ? e["offset"] : e["target"];
    const std::string vk = key + (has_offset ? ".offset" : ".target");
    if (!v.IsSequence() || v.size() != 3)
      throw ConfigError(name, line_of(v), vk, "must be [x, y, z]");
    for (int a = 0; a < 3; ++a) d.value[a] = number(v[static_cast<std::size_t>(a)], name, vk);
    d.absolute = has_target;
    if (const YAML::Node w = e["weight"]) {
      d.weight = number(w, name, key + ".weight");
      if (!(d.weight > 0.0) || d.weight > 1e9) {
        throw ConfigError(name, line_of(w), key + ".weight", "must be in (0, 1e9]");
      }
    }
    out.push_back(std::move(d));
  }
  return out;
}

std::vector<JointEdit> load_edits(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open edits file " + path.string());
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_edits(ss.str(), path.string());
}

std::string format_edits(const std::vector<JointEdit>& edits) {
  // Written by hand, not by YAML::Emitter: a flow list per edit keeps one edit to a line, as
  // people write them, and the numbers round-trip exactly.
  std::ostringstream out;
  out.precision(17);
  out << "# toonstage stretch edits (toonstage stretch --edits FILE, stretch.edits)\n";
  out << "edits:" << (edits.empty() ? " []\n" : "\n");
  for (const JointEdit& e : edits) {
    YAML::Emitter name;  // quotes a joint name that needs it (mixamorig:Hips, names with spaces)
    name << e.joint;
    out << "  - {joint: " << name.c_str();
    if (e.first_frame != 0 || e.last_frame >= 0)
      out << ", frames: [" << e.first_frame << ", "
          << (e.last_frame >= 0 ? e.last_frame : 1'000'000'000) << "]";
    out << (e.absolute ? ", target: [" : ", offset: [") << e.value[0] << ", " << e.value[1] << ", "
        << e.value[2] << "]";
    if (e.weight != 1.0) out << ", weight: " << e.weight;
    out << "}\n";
  }
  return out.str();
}

std::vector<int> end_effectors(const motion::Skeleton& s) {
  std::vector<int> out;
  for (int j = 0; j < s.size(); ++j) {
    if (s.joint(j).is_end_site) continue;
    bool leaf = true;
    for (int c : s.joint(j).children) leaf = leaf && s.joint(c).is_end_site;
    if (leaf) out.push_back(j);
  }
  return out;
}

}  // namespace toonstage::stretch
