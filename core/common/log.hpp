#pragma once
// Categorised logging over spdlog. Library code logs through a category logger
// (log::get("hub")), never std::cout; levels are set at run time per category with a spec such
// as "info,hub=debug,aravis=warn".
#include <spdlog/spdlog.h>

#include <memory>
#include <string>
#include <string_view>

namespace toonstage::log {

// The logger of a category, created on first use with the current default level.
std::shared_ptr<spdlog::logger> get(const std::string& category);

// Applies "LEVEL" or "LEVEL,cat=LEVEL,...". Returns false (and changes nothing) when the spec
// does not parse; `error` then says which part.
bool set_levels(std::string_view spec, std::string* error = nullptr);
// Whether set_levels would accept `spec`, without changing anything (the config parser's check).
bool check_levels(std::string_view spec, std::string* error = nullptr);

// Sends every category to stderr with a compact pattern (the daemon under systemd: journald
// adds its own timestamps, so `journal_style` drops them).
void init_stderr(bool journal_style = false);

}  // namespace toonstage::log
