// toonstage: the offline tools of the stage (formats, filters, solvers, renders) and a client
// for a running toonstaged.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <exception>
#include <memory>

#include "core/common/error.hpp"
#include "core/common/log.hpp"
#include "core/common/version.hpp"
#include "firmware-host/cli/command.hpp"

namespace toonstage::cli {
std::vector<CommandSpec>& command_registry() {
  static std::vector<CommandSpec> registry;
  return registry;
}
}  // namespace toonstage::cli

int main(int argc, char** argv) {
  using namespace toonstage;
  CLI::App app{"toonstage: cartoon motion tools for capture stages, and a client for toonstaged"};
  app.set_version_flag("--version", std::string("toonstage ") + kVersion);
  app.require_subcommand(1);
  std::string log_levels = "warn";
  app.add_option("--log", log_levels, "Log levels, e.g. 'info' or 'warn,c3d=debug'")
      ->capture_default_str();

  auto& registry = cli::command_registry();
  std::sort(registry.begin(), registry.end(),
            [](const auto& a, const auto& b) { return a.name < b.name; });
  cli::Runner selected;
  std::string selected_name;
  for (auto& spec : registry) {
    CLI::App* sub = app.add_subcommand(spec.name, spec.description);
    auto runner = std::make_shared<cli::Runner>(spec.setup(*sub));
    sub->callback([runner, &selected, &selected_name, name = spec.name] {
      selected = *runner;
      selected_name = name;
    });
  }
  CLI11_PARSE(app, argc, argv);

  log::init_stderr();
  std::string error;
  if (!log::set_levels(log_levels, &error)) {
    std::fprintf(stderr, "toonstage: --log: %s\n", error.c_str());
    return 2;
  }
  try {
    return selected ? selected() : 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "toonstage %s: %s\n", selected_name.c_str(), e.what());
    return 1;
  }
}
