// libFuzzer target: the HTTP API's JSON bodies, through the functions the handlers call
// (firmware-host/daemon/monitor_server.cpp): nlohmann::json::parse of the body, then for
// PUT /api/params the live-parameter validation (apply_json), and for POST /api/takes the take
// name check (is_safe_take_name); plus the Authorization header check.
// Properties: parsing throws only json::parse_error (-> 400); a rejected patch leaves the
// parameters untouched and says why (-> 422); an accepted patch yields parameters the API
// accepts again (every value in its schema range); an accepted take name cannot leave the takes
// folder; only the exact bearer token authorizes.
#include <nlohmann/json.hpp>

#include <string>
#include <string_view>

#include "firmware-host/daemon/auth.hpp"
#include "firmware-host/daemon/config.hpp"
#include "tests/fuzz/fuzz_target.hpp"

namespace {

using toonstage::fuzz::check;

void params_put(const nlohmann::json& patch) {
  toonstage::host::LiveParams params;
  const toonstage::host::LiveParams before = params;
  std::string err;
  if (!toonstage::host::apply_json(patch, params, &err)) {
    check(!err.empty(), "patch rejected without a message");
    check(params == before && params.version == before.version,
          "a rejected patch changed the parameters");
    return;
  }
  check(params.version == before.version + 1, "an accepted patch did not bump the version");
  nlohmann::json j = toonstage::host::to_json(params);
  j.erase("version");
  toonstage::host::LiveParams again;
  check(toonstage::host::apply_json(j, again, &err),
        "accepted parameters are not accepted again: " + err);
  check(again == params, "accepted parameters do not survive to_json/apply_json");
  (void)toonstage::host::live_params_document(params).dump();
}

void check_take_name(std::string_view name) {
  if (!toonstage::host::is_safe_take_name(name)) return;
  check(!name.empty() && name.size() <= 64, "take name length");
  check(name.front() != '.', "take name starting with '.' accepted");
  check(name.find('/') == std::string_view::npos && name.find('\\') == std::string_view::npos &&
            name.find('\0') == std::string_view::npos,
        "take name with a path separator accepted");
}

void takes_post(const nlohmann::json& body) {
  for (const auto& [k, v] : body.items()) {
    if (k == "name" && v.is_string()) check_take_name(v.get<std::string>());
  }
}

}  // namespace

TOONSTAGE_FUZZ_TARGET(api_json) {
  const std::string body(reinterpret_cast<const char*>(data), size);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(body);
  } catch (const nlohmann::json::exception&) {
    // Answered 400 by the server's json_body. Not only parse_error: a number out of double
    // range ("1e999") throws out_of_range.406, which once escaped as a 500
    // (regressions/api_json/number-overflow-*).
    j = nlohmann::json();
  }
  if (j.is_object()) {
    params_put(j);
    takes_post(j);
  }
  check_take_name(body);
  const std::string token = "0123456789abcdef0123456789abcdef";
  if (toonstage::host::bearer_matches(body, token)) {
    // Whatever spelling the header check tolerates, the credential itself must be the token.
    check(body.find(token) != std::string::npos, "authorized without the token");
  }
  check(toonstage::host::bearer_matches("Bearer " + token, token), "the right token is refused");
  return 0;
}
