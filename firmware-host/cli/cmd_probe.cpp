// toonstage probe CONFIG: opens every device the stage config names (markers, cameras, sync),
// streams for a moment, and reports each one's state, identity and health. Exit 1 when any
// device fails to open or start.
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "core/appearance/camera.hpp"
#include "firmware-host/cli/command.hpp"
#include "firmware-host/daemon/config.hpp"
#include "firmware-host/daemon/device_factory.hpp"
#include "firmware-host/daemon/stage_devices.hpp"

namespace {

using nlohmann::json;
namespace dr = toonstage::drivers;
using toonstage::Status;

using toonstage::host::camera_spec;
using toonstage::host::health_json;
using toonstage::host::info_json;
using toonstage::host::marker_spec;
using toonstage::host::sync_spec;

// Opens, streams for `seconds`, stops; fills `out`. Returns whether it worked.
template <typename Device, typename Callback>
bool exercise(Device& dev, double seconds, Callback cb, json& out) {
  Status s = dev.open();
  if (s && seconds > 0) {
    s = dev.start(cb);
    if (s) {
      std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
      out["health_streaming"] = health_json(dev.health());
      dev.stop();
    }
  }
  out["ok"] = s.is_ok();
  if (!s) out["error"] = s.message();
  out["info"] = info_json(dev.info());
  out["health"] = health_json(dev.health());
  dev.close();
  return s.is_ok();
}

void print_device(const json& d) {
  const auto& h = d.contains("health_streaming") ? d["health_streaming"] : d["health"];
  std::printf("%-8s %-16s %-14s %s", d["class"].get<std::string>().c_str(),
              d["id"].get<std::string>().c_str(), d["backend"].get<std::string>().c_str(),
              d["ok"].get<bool>() ? "ok" : "FAILED");
  if (d["ok"].get<bool>()) {
    std::printf("  %s, %llu frames, %.1f fps, %llu drops", h["state"].get<std::string>().c_str(),
                static_cast<unsigned long long>(h["frames"].get<std::uint64_t>()),
                h["fps"].get<double>(),
                static_cast<unsigned long long>(h["drops"].get<std::uint64_t>()));
    const auto& info = d["info"];
    if (!info["model"].get<std::string>().empty())
      std::printf("  [%s", info["model"].get<std::string>().c_str());
    if (!info["serial"].get<std::string>().empty())
      std::printf(" %s", info["serial"].get<std::string>().c_str());
    if (!info["model"].get<std::string>().empty()) std::printf("]");
    std::printf("\n");
  } else {
    std::printf("  %s\n", d["error"].get<std::string>().c_str());
  }
}

int run(const std::string& file, double seconds, bool as_json) {
  const auto config = toonstage::host::load_config(file);  // ConfigError: file:line: key
  json devices = json::array();
  bool all_ok = true;
  {
    json d = {{"class", "markers"}, {"id", "markers"}, {"backend", config.markers.backend}};
    std::unique_ptr<dr::MarkerSource> src;
    Status s = toonstage::host::make_marker_source(marker_spec(config), &src);
    if (!s) {
      d["ok"] = false;
      d["error"] = s.message();
    } else {
      all_ok &= exercise(
          *src, seconds, [](std::shared_ptr<const toonstage::stage::MarkerFrame>) {}, d);
    }
    all_ok &= s.is_ok();
    devices.push_back(d);
  }
  for (std::size_t i = 0; i < config.cameras.size(); ++i) {
    json d = {{"class", "camera"},
              {"id", config.cameras[i].name},
              {"backend", config.cameras[i].backend}};
    std::unique_ptr<dr::CameraDevice> cam;
    auto spec = camera_spec(config, i);
    if (!config.cameras[i].calibration.empty()) {
      // A calibrated sim camera renders from its calibrated viewpoint.
      try {
        spec.calibration =
            toonstage::appearance::load_camera(config.resolve(config.cameras[i].calibration));
      } catch (const std::exception& e) {
        d["calibration_error"] = e.what();
      }
    }
    Status s = toonstage::host::make_camera(spec, &cam);
    if (!s) {
      d["ok"] = false;
      d["error"] = s.message();
    } else {
      all_ok &= exercise(
          *cam, seconds, [](std::shared_ptr<const toonstage::stage::CameraFrame>) {}, d);
    }
    all_ok &= s.is_ok();
    devices.push_back(d);
  }
  {
    json d = {{"class", "sync"}, {"id", "sync"}, {"backend", config.sync.backend}};
    std::unique_ptr<dr::SyncLine> line;
    Status s = toonstage::host::make_sync_line(sync_spec(config), &line);
    if (!s) {
      d["ok"] = false;
      d["error"] = s.message();
    } else {
      all_ok &= exercise(
          *line, seconds, [](const toonstage::stage::SyncPulse&) {}, d);
    }
    all_ok &= s.is_ok();
    devices.push_back(d);
  }
  if (as_json) {
    std::printf("%s\n", json{{"config", config.file.string()}, {"ok", all_ok}, {"devices", devices}}
                            .dump(2)
                            .c_str());
  } else {
    std::printf("stage '%s' (%s)\n", config.stage_name.c_str(), config.file.string().c_str());
    for (const auto& d : devices) print_device(d);
  }
  return all_ok ? 0 : 1;
}

toonstage::cli::CommandRegistrar reg(
    "probe", "Open every device of a stage config and report its state",
    [](CLI::App& sub) -> toonstage::cli::Runner {
      auto file = std::make_shared<std::string>();
      auto seconds = std::make_shared<double>(1.0);
      auto json_out = std::make_shared<bool>(false);
      sub.add_option("CONFIG", *file, "Stage config (YAML)")->required();
      sub.add_option("--seconds", *seconds, "Stream each device this long (0: open only)")
          ->capture_default_str()
          ->check(CLI::Range(0.0, 60.0));
      sub.add_flag("--json", *json_out, "One JSON object");
      return [file, seconds, json_out] { return run(*file, *seconds, *json_out); };
    });

}  // namespace
