#pragma once
// toonstaged as a library: loads the config, refuses root unless told, sets up the state
// directory, token, recorder, OSC, monitor and pipeline, then serves until SIGTERM/SIGINT
// (SIGHUP re-reads the live parameters). main.cpp only parses the command line.
#include <filesystem>
#include <optional>
#include <string>

namespace toonstage::host {

struct DaemonOptions {
  std::optional<std::filesystem::path> config;  // none: the embedded sim-stage.yaml
  bool allow_root = false;
  std::optional<std::string> state_directory;      // overrides daemon.state_directory
  std::optional<std::string> bind;                 // overrides monitor.bind
  std::optional<int> port;                         // overrides monitor.port
  std::optional<std::string> log_levels;           // overrides daemon.log_level
  bool journal_log = false;                        // log without timestamps (journald adds them)
  std::optional<std::filesystem::path> port_file;  // write the bound monitor port here
  bool check_only = false;                         // validate the config and exit
};

// Runs the daemon in the calling thread until a stop signal. Returns the process exit code.
int run_daemon(const DaemonOptions& options);

// Where state goes: the option, else the config's daemon.state_directory, else
// $STATE_DIRECTORY (systemd's StateDirectory=), else /var/lib/toonstage.
std::filesystem::path resolve_state_directory(const std::optional<std::string>& option,
                                              const std::string& configured);

}  // namespace toonstage::host
