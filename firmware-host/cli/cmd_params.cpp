// toonstage params [KEY=VALUE ...]: shows or changes a running toonstaged's live parameters.
#include <cstdio>
#include <memory>

#include "firmware-host/cli/client_options.hpp"
#include "firmware-host/cli/command.hpp"

namespace {

using namespace toonstage;

static cli::CommandRegistrar reg(
    "params", "Show or set a running toonstaged's live parameters (KEY=VALUE, JSON values)",
    [](CLI::App& sub) -> cli::Runner {
      auto c = std::make_shared<cli::ClientOptions>();
      auto sets = std::make_shared<std::vector<std::string>>();
      c->add_to(sub, true);
      sub.add_option("SETTINGS", *sets, "e.g. filter.sigma_s=0.08 filter.mode='\"live\"'");
      return [c, sets] {
        host::HttpReply r;
        if (sets->empty()) {
          if (Status s = host::http_call(c->url, "GET", "/api/params", "", "", &r); !s)
            throw Error(s.message());
        } else {
          nlohmann::json patch = nlohmann::json::object();
          for (const auto& kv : *sets) {
            const auto eq = kv.find('=');
            if (eq == std::string::npos) throw Error("'" + kv + "' is not KEY=VALUE");
            const std::string value = kv.substr(eq + 1);
            auto v = nlohmann::json::parse(value, nullptr, false);
            // Bare words are strings (filter.mode=live).
            patch[kv.substr(0, eq)] = v.is_discarded() ? nlohmann::json(value) : v;
          }
          if (Status s =
                  host::http_call(c->url, "PUT", "/api/params", patch.dump(), c->token(), &r);
              !s)
            throw Error(s.message());
        }
        std::printf("%s\n", cli::pretty(r.body).c_str());
        return r.status == 200 ? 0 : 1;
      };
    });

}  // namespace
