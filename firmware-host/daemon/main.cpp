// toonstaged: the stage daemon.
#include <CLI/CLI.hpp>

#include <unistd.h>
#include <csignal>
#include <cstdio>
#include <filesystem>

#include "core/common/log.hpp"
#include "core/common/version.hpp"

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) {
  g_stop = 1;
}
}  // namespace

int main(int argc, char** argv) {
  using namespace toonstage;
  CLI::App app{"toonstaged: live cartoon preview daemon for a motion-capture stage"};
  app.set_version_flag("--version", std::string("toonstaged ") + kVersion);
  std::string config = "config/sim-stage.yaml";
  app.add_option("-c,--config", config, "Stage configuration (YAML)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  log::init_stderr();
  auto logger = log::get("daemon");
  if (!std::filesystem::exists(config)) {
    logger->error("{}: no such configuration file", config);
    return 1;
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  logger->info("toonstaged {} started with {}", kVersion, config);
  while (!g_stop) pause();
  logger->info("stopping");
  return 0;
}
