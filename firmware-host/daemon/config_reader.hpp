#pragma once
// A validating walker over a yaml-cpp tree: every read names its key, type and range, and every
// failure is a ConfigError naming the file, the line (from yaml-cpp's Marks) and the dotted key.
// A section remembers which keys were read, so finish() can reject the ones nobody asked for
// (a misspelt key is an error, never silently ignored).
#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <functional>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "core/common/error.hpp"

namespace toonstage::host {

// Every key a reader looked at (dotted, list items as "cameras[].name"), with what it accepts.
// The docs test compares this against docs/configuration.md.
struct KeyRecord {
  std::string key;
  std::string type;
  std::string range;
};

class ConfigSection {
 public:
  // `node` may be null/undefined (a missing section: every read returns its default).
  ConfigSection(YAML::Node node, std::string path, std::string file, std::size_t line,
                std::vector<KeyRecord>* keys = nullptr, std::string schema_path = {});

  double number(const std::string& key, double def, double min, double max);
  std::int64_t integer(const std::string& key, std::int64_t def, std::int64_t min,
                       std::int64_t max);
  bool boolean(const std::string& key, bool def);
  std::string string(const std::string& key, const std::string& def);
  std::string choice(const std::string& key, const std::string& def,
                     const std::vector<std::string>& allowed);
  std::vector<std::string> string_list(const std::string& key, const std::vector<std::string>& def,
                                       std::size_t min_items, std::size_t max_items);
  // A string, or a mapping of names to names (e.g. a joint map written inline): the mapping's
  // pairs go to `pairs` with their lines, and "" is returned; a string comes back as it is.
  struct NamePair {
    std::string from, to;
    std::size_t line = 0;
  };
  std::string string_or_map(const std::string& key, const std::string& def,
                            std::vector<NamePair>& pairs);
  ConfigSection section(const std::string& key);
  // Items of a sequence of mappings (empty when absent).
  std::vector<ConfigSection> list(const std::string& key, std::size_t max_items);
  bool has(const std::string& key) const;

  // Throws on the first key that was never read.
  void finish() const;

  [[noreturn]] void fail(const std::string& key, const std::string& message) const;
  std::size_t line_of(const std::string& key) const;
  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }

 private:
  std::optional<YAML::Node> child(const std::string& key, const std::string& type,
                                  const std::string& range);
  std::string dotted(const std::string& key) const;
  std::string schema_key(const std::string& key) const;
  std::string scalar_text(const YAML::Node& n, const std::string& key, const std::string& type);

  YAML::Node node_;
  std::string path_;
  std::string file_;
  std::size_t line_;
  std::vector<KeyRecord>* keys_;
  std::string schema_path_;
  std::set<std::string> read_;
};

// Parses `text` (named `file` in errors); a YAML syntax error becomes a ConfigError at its line.
YAML::Node parse_yaml(const std::string& text, const std::string& file);

}  // namespace toonstage::host
