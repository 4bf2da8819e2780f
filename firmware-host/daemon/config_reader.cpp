#include "firmware-host/daemon/config_reader.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace toonstage::host {
namespace {

std::string fmt_number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// (Built with append: GCC 12 warns falsely (-Wrestrict) on "[" + std::string temporaries.)
std::string bracket(const std::string& a, const std::string& b) {
  std::string r("[");
  r.append(a).append(", ").append(b).append("]");
  return r;
}

std::size_t mark_line(const YAML::Node& n, std::size_t fallback) {
  if (!n.IsDefined()) return fallback;
  const auto m = n.Mark();
  return m.line >= 0 ? static_cast<std::size_t>(m.line) + 1 : fallback;
}

const char* kind_name(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null: return "null";
    case YAML::NodeType::Scalar: return "a scalar";
    case YAML::NodeType::Sequence: return "a list";
    case YAML::NodeType::Map: return "a mapping";
    default: return "undefined";
  }
}

}  // namespace

YAML::Node parse_yaml(const std::string& text, const std::string& file) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    const std::size_t line = e.mark.line >= 0 ? static_cast<std::size_t>(e.mark.line) + 1 : 0;
    throw ConfigError(file, line, "", "YAML syntax error: " + e.msg);
  }
}

ConfigSection::ConfigSection(YAML::Node node, std::string path, std::string file, std::size_t line,
                             std::vector<KeyRecord>* keys, std::string schema_path)
    : node_(std::move(node)),
      path_(std::move(path)),
      file_(std::move(file)),
      line_(line),
      keys_(keys),
      schema_path_(schema_path.empty() ? path_ : std::move(schema_path)) {
  if (node_.IsDefined() && !node_.IsNull() && !node_.IsMap()) {
    throw ConfigError(file_, mark_line(node_, line_), path_.empty() ? "(top level)" : path_,
                      std::string("expected a mapping, found ") + kind_name(node_));
  }
}

std::string ConfigSection::dotted(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

std::string ConfigSection::schema_key(const std::string& key) const {
  return schema_path_.empty() ? key : schema_path_ + "." + key;
}

bool ConfigSection::has(const std::string& key) const {
  if (!node_.IsMap()) return false;
  const YAML::Node& map = node_;
  return map[key].IsDefined() && !map[key].IsNull();
}

std::size_t ConfigSection::line_of(const std::string& key) const {
  if (node_.IsMap()) {
    for (const auto& kv : node_) {
      // Non-scalar keys ("{a: 1}: x") are refused by finish(); as<string> would throw here.
      if (kv.first.IsScalar() && kv.first.Scalar() == key) return mark_line(kv.first, line_);
    }
  }
  return line_;
}

void ConfigSection::fail(const std::string& key, const std::string& message) const {
  throw ConfigError(file_, line_of(key), dotted(key), message);
}

std::optional<YAML::Node> ConfigSection::child(const std::string& key, const std::string& type,
                                               const std::string& range) {
  read_.insert(key);
  if (keys_) {
    const std::string k = schema_key(key);
    if (std::none_of(keys_->begin(), keys_->end(), [&](const KeyRecord& r) { return r.key == k; }))
      keys_->push_back({k, type, range});
  }
  if (!node_.IsMap()) return std::nullopt;
  const YAML::Node& map = node_;  // const lookup: never inserts a zombie key
  YAML::Node n = map[key];
  if (!n.IsDefined() || n.IsNull()) return std::nullopt;
  return n;
}

std::string ConfigSection::scalar_text(const YAML::Node& n, const std::string& key,
                                       const std::string& type) {
  if (!n.IsScalar()) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      "expected " + type + ", found " + kind_name(n));
  }
  return n.Scalar();
}

std::string ConfigSection::string_or_map(const std::string& key, const std::string& def,
                                         std::vector<NamePair>& pairs) {
  pairs.clear();
  auto found = child(key, "string or mapping", "");
  if (!found) return def;
  const YAML::Node n = *found;
  if (n.IsScalar()) return n.Scalar();
  if (!n.IsMap()) {
    throw ConfigError(
        file_, mark_line(n, line_), dotted(key),
        std::string("expected a string or a mapping of names, found ") + kind_name(n));
  }
  for (const auto& kv : n) {
    if (!kv.first.IsScalar() || !kv.second.IsScalar() || kv.first.Scalar().empty() ||
        kv.second.Scalar().empty()) {
      throw ConfigError(file_, mark_line(kv.first, line_), dotted(key),
                        "each entry is `NAME: NAME` (two non-empty names)");
    }
    pairs.push_back({kv.first.Scalar(), kv.second.Scalar(), mark_line(kv.first, line_)});
  }
  if (pairs.empty()) throw ConfigError(file_, mark_line(n, line_), dotted(key), "empty mapping");
  return "";
}

double ConfigSection::number(const std::string& key, double def, double min, double max) {
  const std::string range = bracket(fmt_number(min), fmt_number(max));
  auto found = child(key, "number", range);
  if (!found) return def;
  const YAML::Node n = *found;
  const std::string text = scalar_text(n, key, "a number");
  double v = 0;
  try {
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      "expected a number, found '" + text + "'");
  }
  if (!(v >= min && v <= max)) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      "value " + text + " is out of range " + range);
  }
  return v;
}

std::int64_t ConfigSection::integer(const std::string& key, std::int64_t def, std::int64_t min,
                                    std::int64_t max) {
  const std::string range = bracket(std::to_string(min), std::to_string(max));
  auto found = child(key, "integer", range);
  if (!found) return def;
  const YAML::Node n = *found;
  const std::string text = scalar_text(n, key, "an integer");
  std::int64_t v = 0;
  try {
    v = n.as<std::int64_t>();
  } catch (const YAML::Exception&) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      "expected an integer, found '" + text + "'");
  }
  if (v < min || v > max) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      "value " + text + " is out of range " + range);
  }
  return v;
}

bool ConfigSection::boolean(const std::string& key, bool def) {
  auto found = child(key, "boolean", "true/false");
  if (!found) return def;
  const YAML::Node n = *found;
  const std::string text = scalar_text(n, key, "a boolean");
  try {
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      "expected true or false, found '" + text + "'");
  }
}

std::string ConfigSection::string(const std::string& key, const std::string& def) {
  auto found = child(key, "string", "");
  if (!found) return def;
  const YAML::Node n = *found;
  return scalar_text(n, key, "a string");
}

std::string ConfigSection::choice(const std::string& key, const std::string& def,
                                  const std::vector<std::string>& allowed) {
  std::string range;
  for (const auto& a : allowed) range += (range.empty() ? "" : " | ") + a;
  auto found = child(key, "choice", range);
  if (!found) return def;
  const YAML::Node n = *found;
  const std::string v = scalar_text(n, key, "one of " + range);
  if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      "'" + v + "' is not one of " + range);
  }
  return v;
}

std::vector<std::string> ConfigSection::string_list(const std::string& key,
                                                    const std::vector<std::string>& def,
                                                    std::size_t min_items, std::size_t max_items) {
  const std::string range =
      std::to_string(min_items) + " to " + std::to_string(max_items) + " items";
  auto found = child(key, "list of strings", range);
  if (!found) return def;
  const YAML::Node n = *found;
  if (!n.IsSequence()) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      std::string("expected a list, found ") + kind_name(n));
  }
  if (n.size() < min_items || n.size() > max_items) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      "has " + std::to_string(n.size()) + " items, expected " + range);
  }
  std::vector<std::string> out;
  for (const auto& item : n) out.push_back(scalar_text(item, key, "a string"));
  return out;
}

ConfigSection ConfigSection::section(const std::string& key) {
  auto found = child(key, "section", "");
  return ConfigSection(found ? *found : YAML::Node(YAML::NodeType::Null), dotted(key), file_,
                       line_of(key), keys_, schema_key(key));
}

std::vector<ConfigSection> ConfigSection::list(const std::string& key, std::size_t max_items) {
  auto found = child(key, "list", "up to " + std::to_string(max_items) + " items");
  std::vector<ConfigSection> out;
  if (!found) return out;
  const YAML::Node n = *found;
  if (!n.IsSequence()) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      std::string("expected a list, found ") + kind_name(n));
  }
  if (n.size() > max_items) {
    throw ConfigError(file_, mark_line(n, line_), dotted(key),
                      "has " + std::to_string(n.size()) + " items, at most " +
                          std::to_string(max_items) + " allowed");
  }
  for (std::size_t i = 0; i < n.size(); ++i) {
    out.emplace_back(n[i], dotted(key) + "[" + std::to_string(i) + "]", file_,
                     mark_line(n[i], line_), keys_, schema_key(key) + "[]");
  }
  return out;
}

void ConfigSection::finish() const {
  if (!node_.IsMap()) return;
  for (const auto& kv : node_) {
    if (!kv.first.IsScalar()) {  // a complex key: as<string> throws YAML::BadConversion
      throw ConfigError(file_, mark_line(kv.first, line_), dotted("?"),
                        "keys must be plain names, not " + std::string(kind_name(kv.first)));
    }
    const std::string k = kv.first.Scalar();
    if (!read_.count(k)) {
      throw ConfigError(file_, mark_line(kv.first, line_), dotted(k), "unknown key");
    }
  }
}

}  // namespace toonstage::host
