#include "core/common/log.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>

#include <map>
#include <mutex>
#include <vector>

namespace toonstage::log {
namespace {

struct Registry {
  std::mutex mutex;
  spdlog::sink_ptr sink = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
  spdlog::level::level_enum default_level = spdlog::level::info;
  std::map<std::string, spdlog::level::level_enum> overrides;
  std::map<std::string, std::shared_ptr<spdlog::logger>> loggers;
};

Registry& registry() {
  static Registry r;
  return r;
}

bool parse_level(std::string_view text, spdlog::level::level_enum* out) {
  const std::string s(text);
  for (int l = spdlog::level::trace; l <= spdlog::level::off; ++l) {
    const auto name = spdlog::level::to_string_view(static_cast<spdlog::level::level_enum>(l));
    if (s == std::string(name.data(), name.size())) {
      *out = static_cast<spdlog::level::level_enum>(l);
      return true;
    }
  }
  if (s == "warning" || s == "warn") {  // spdlog 1.10 names it "warning"
    *out = spdlog::level::warn;
    return true;
  }
  return false;
}

}  // namespace

std::shared_ptr<spdlog::logger> get(const std::string& category) {
  auto& r = registry();
  std::lock_guard lock(r.mutex);
  auto it = r.loggers.find(category);
  if (it != r.loggers.end()) return it->second;
  auto logger = std::make_shared<spdlog::logger>(category, r.sink);
  auto o = r.overrides.find(category);
  logger->set_level(o != r.overrides.end() ? o->second : r.default_level);
  r.loggers.emplace(category, logger);
  return logger;
}

namespace {

// Parses "LEVEL[,cat=LEVEL...]": the default level (unchanged when the spec names none) and the
// per-category overrides.
bool parse_levels(std::string_view spec, spdlog::level::level_enum& default_level,
                  std::map<std::string, spdlog::level::level_enum>& overrides, std::string* error) {
  std::size_t pos = 0;
  while (pos <= spec.size()) {
    const std::size_t comma = spec.find(',', pos);
    const std::string_view part =
        spec.substr(pos, comma == std::string_view::npos ? std::string_view::npos : comma - pos);
    if (!part.empty()) {
      const std::size_t eq = part.find('=');
      spdlog::level::level_enum level{};
      const std::string_view level_text = eq == std::string_view::npos ? part : part.substr(eq + 1);
      if (!parse_level(level_text, &level)) {
        if (error) *error = "unknown log level '" + std::string(level_text) + "'";
        return false;
      }
      if (eq == std::string_view::npos) {
        default_level = level;
      } else {
        overrides[std::string(part.substr(0, eq))] = level;
      }
    }
    if (comma == std::string_view::npos) break;
    pos = comma + 1;
  }
  return true;
}

}  // namespace

bool check_levels(std::string_view spec, std::string* error) {
  spdlog::level::level_enum default_level = spdlog::level::info;
  std::map<std::string, spdlog::level::level_enum> overrides;
  return parse_levels(spec, default_level, overrides, error);
}

bool set_levels(std::string_view spec, std::string* error) {
  spdlog::level::level_enum default_level = registry().default_level;
  std::map<std::string, spdlog::level::level_enum> overrides;
  if (!parse_levels(spec, default_level, overrides, error)) return false;
  auto& r = registry();
  std::lock_guard lock(r.mutex);
  r.default_level = default_level;
  for (auto& [name, level] : overrides) r.overrides[name] = level;
  for (auto& [name, logger] : r.loggers) {
    auto o = r.overrides.find(name);
    logger->set_level(o != r.overrides.end() ? o->second : r.default_level);
  }
  return true;
}

void init_stderr(bool journal_style) {
  auto& r = registry();
  std::lock_guard lock(r.mutex);
  r.sink->set_pattern(journal_style ? "[%n] %l: %v" : "%H:%M:%S.%e [%n] %^%l%$: %v");
}

}  // namespace toonstage::log
