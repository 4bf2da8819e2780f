// libFuzzer target: the daemon's config loader (firmware-host/daemon/config.hpp, parse_config:
// yaml-cpp + the validating schema walker).
// Properties: any text is either a valid DaemonConfig or a ConfigError naming the file, line
// and key (no yaml-cpp exception, no std exception leaks out); the live parameters of an
// accepted config are acceptable to the API as they are (to_json -> apply_json gives them back).
#include <string>

#include "core/common/error.hpp"
#include "firmware-host/daemon/config.hpp"
#include "tests/fuzz/fuzz_target.hpp"

TOONSTAGE_FUZZ_TARGET(config) {
  using toonstage::fuzz::check;
  const std::string text(reinterpret_cast<const char*>(data), size);
  toonstage::host::DaemonConfig cfg;
  try {
    cfg = toonstage::host::parse_config(text, "fuzz.yaml");
  } catch (const toonstage::ConfigError& e) {
    check(e.file() == "fuzz.yaml", std::string("ConfigError names the wrong file: ") + e.what());
    toonstage::fuzz::check_located(e.what(), "fuzz.yaml");
    return 0;
  }
  nlohmann::json j = toonstage::host::to_json(cfg.params);
  j.erase("version");
  toonstage::host::LiveParams again;
  std::string err;
  check(toonstage::host::apply_json(j, again, &err),
        "the API rejects the live parameters of an accepted config: " + err);
  check(again == cfg.params, "live parameters do not survive to_json/apply_json");
  return 0;
}
