#pragma once
// Shared options of the CLI commands that talk to a running toonstaged.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <fstream>
#include <string>

#include "core/common/error.hpp"
#include "firmware-host/daemon/auth.hpp"
#include "firmware-host/daemon/client.hpp"

namespace toonstage::cli {

struct ClientOptions {
  std::string url = "http://127.0.0.1:8080";
  std::string token_file = "/var/lib/toonstage/token";

  void add_to(CLI::App& sub, bool needs_token) {
    sub.add_option("--url", url, "The daemon's monitor address")->capture_default_str();
    if (needs_token)
      sub.add_option("--token-file", token_file,
                     "Bearer token file (the daemon's; readable by group toonstage)")
          ->capture_default_str();
  }
  std::string token() const {
    std::string t;
    if (Status s = host::read_client_token(token_file, &t); !s) throw Error(s.message());
    return t;
  }
};

inline std::string pretty(const std::string& body) {
  auto j = nlohmann::json::parse(body, nullptr, false);
  return j.is_discarded() ? body : j.dump(2);
}

}  // namespace toonstage::cli
