// toonstaged: the stage daemon (see firmware-host/daemon/daemon.hpp).
#include <malloc.h>
#include <CLI/CLI.hpp>

#include "core/common/version.hpp"
#include "firmware-host/daemon/daemon.hpp"

int main(int argc, char** argv) {
  // glibc gives threads their own malloc arenas (up to 8 per core) and keeps what they freed. The
  // daemon starts a thread per take and per client, so each take left ~10 MB behind in arenas
  // nobody reused (the soak's RSS criterion); two arenas hold RSS flat across takes.
  mallopt(M_ARENA_MAX, 2);
  using namespace toonstage;
  CLI::App app{"toonstaged: live cartoon preview daemon for a motion-capture stage"};
  app.set_version_flag("--version", std::string("toonstaged ") + kVersion);
  host::DaemonOptions o;
  std::string config, state, bind, levels, port_file;
  int port = -1;
  app.add_option("-c,--config", config,
                 "Stage configuration (YAML); default: the embedded config/sim-stage.yaml");
  app.add_option("--state-dir", state, "State directory (takes, token, latest toon frame)");
  app.add_option("--bind", bind, "Monitor bind address (overrides monitor.bind)");
  app.add_option("--port", port, "Monitor port, 0 = any free one (overrides monitor.port)")
      ->check(CLI::Range(0, 65535));
  app.add_option("--log", levels, "Log levels, e.g. info,pipeline=debug");
  app.add_option("--port-file", port_file, "Write the bound monitor port to this file");
  app.add_flag("--allow-root", o.allow_root, "Run even as root (not recommended)");
  app.add_flag("--journal-log", o.journal_log, "Log without timestamps (journald adds them)");
  app.add_flag("--check-config", o.check_only, "Validate the configuration and exit");
  CLI11_PARSE(app, argc, argv);
  if (!config.empty()) o.config = config;
  if (!state.empty()) o.state_directory = state;
  if (!bind.empty()) o.bind = bind;
  if (port >= 0) o.port = port;
  if (!levels.empty()) o.log_levels = levels;
  if (!port_file.empty()) o.port_file = port_file;
  return host::run_daemon(o);
}
