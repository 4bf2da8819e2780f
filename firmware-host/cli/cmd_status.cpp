// toonstage status: what a running toonstaged reports (/api/status), as JSON.
#include <cstdio>
#include <memory>

#include <nlohmann/json.hpp>

#include "firmware-host/cli/client_options.hpp"
#include "firmware-host/cli/command.hpp"

namespace {

using namespace toonstage;

static cli::CommandRegistrar reg(
    "status", "Show a running toonstaged's status (devices, queues, latency)",
    [](CLI::App& sub) -> cli::Runner {
      auto c = std::make_shared<cli::ClientOptions>();
      c->add_to(sub, false);
      return [c] {
        host::HttpReply r;
        if (Status s = host::http_call(c->url, "GET", "/api/status", "", "", &r); !s)
          throw Error(s.message());
        std::printf("%s\n", cli::pretty(r.body).c_str());
        return r.status == 200 ? 0 : 1;
      };
    });

}  // namespace
