#pragma once
// How a `toonstage` subcommand plugs into the CLI: each cmd_*.cpp file defines one static
// CommandRegistrar, so adding a command never touches main.cpp.
//
//   static toonstage::cli::CommandRegistrar reg("info", "Describe a BVH or C3D file",
//       [](CLI::App& sub) -> toonstage::cli::Runner {
//         auto file = std::make_shared<std::string>();
//         sub.add_option("FILE", *file)->required();
//         return [file] { ...; return 0; };   // the exit code
//       });
//
// A runner reports failure by returning non-zero or by throwing toonstage::Error (main prints
// "toonstage <cmd>: <what>" and exits 1).
#include <CLI/CLI.hpp>

#include <functional>
#include <string>
#include <vector>

namespace toonstage::cli {

using Runner = std::function<int()>;
using Setup = std::function<Runner(CLI::App&)>;

struct CommandSpec {
  std::string name;
  std::string description;
  Setup setup;
};

std::vector<CommandSpec>& command_registry();

struct CommandRegistrar {
  CommandRegistrar(std::string name, std::string description, Setup setup) {
    command_registry().push_back({std::move(name), std::move(description), std::move(setup)});
  }
};

}  // namespace toonstage::cli
