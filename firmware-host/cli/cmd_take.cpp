// toonstage take start [NAME] | stop | list: the recorder of a running toonstaged.
#include <cstdio>
#include <memory>

#include "firmware-host/cli/client_options.hpp"
#include "firmware-host/cli/command.hpp"

namespace {

using namespace toonstage;

static cli::CommandRegistrar reg(
    "take", "Start, stop or list takes on a running toonstaged", [](CLI::App& sub) -> cli::Runner {
      auto c = std::make_shared<cli::ClientOptions>();
      auto action = std::make_shared<std::string>();
      auto name = std::make_shared<std::string>();
      c->add_to(sub, true);
      sub.add_option("ACTION", *action, "start | stop | list")
          ->required()
          ->check(CLI::IsMember({"start", "stop", "list"}));
      sub.add_option("NAME", *name, "Take name for start (default: take-DATE-TIME)");
      return [c, action, name] {
        host::HttpReply r;
        Status s;
        if (*action == "list") {
          s = host::http_call(c->url, "GET", "/api/takes", "", "", &r);
        } else if (*action == "start") {
          nlohmann::json body = nlohmann::json::object();
          if (!name->empty()) body["name"] = *name;
          s = host::http_call(c->url, "POST", "/api/takes", body.dump(), c->token(), &r);
        } else {
          s = host::http_call(c->url, "POST", "/api/takes/stop", "", c->token(), &r);
        }
        if (!s) throw Error(s.message());
        std::printf("%s\n", cli::pretty(r.body).c_str());
        return r.status / 100 == 2 ? 0 : 1;
      };
    });

}  // namespace
