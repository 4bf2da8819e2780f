// toonstage devices: the capture hardware this machine can see (USB marker hubs, V4L2 nodes,
// Aravis cameras, GPIO chips), as text or JSON (--json). Nothing present is a clean, empty
// answer, not an error.
#include <nlohmann/json.hpp>

#include <cstdio>
#include <memory>
#include <string>

#include "drivers/sync/sync_line.hpp"
#include "firmware-host/cli/command.hpp"
#include "firmware-host/daemon/device_factory.hpp"
#ifdef TOONSTAGE_HAVE_LIBUSB
#include "drivers/markers/hub/usb_transport.hpp"
#endif
#ifdef TOONSTAGE_HAVE_V4L2
#include "drivers/cameras/v4l2/v4l2_camera.hpp"
#endif
#ifdef TOONSTAGE_HAVE_ARAVIS
#include "drivers/cameras/aravis/aravis_camera.hpp"
#endif

namespace {

using nlohmann::json;
namespace dr = toonstage::drivers;

json discover(bool all_usb) {
  json out = {{"usb_hubs", json::array()},
              {"v4l2", json::array()},
              {"aravis", json::array()},
              {"gpio_chips", json::array()},
              {"notes", json::array()}};
#ifdef TOONSTAGE_HAVE_LIBUSB
  {
    auto api = dr::hub::make_libusb_api(dr::hub::kDefaultHubVid, dr::hub::kDefaultHubPid);
    std::vector<dr::hub::UsbDeviceEntry> list;
    if (int r = api->list(&list); r < 0) {
      out["notes"].push_back("usb: cannot enumerate (" + api->error_name(r) + ")");
    }
    for (const auto& d : list) {
      const bool hub = d.vid == dr::hub::kDefaultHubVid && d.pid == dr::hub::kDefaultHubPid;
      if (!hub && !all_usb) continue;
      char id[16];
      std::snprintf(id, sizeof id, "%04x:%04x", d.vid, d.pid);
      out["usb_hubs"].push_back({{"id", id},
                                 {"bus", d.bus},
                                 {"address", d.address},
                                 {"serial", d.serial},
                                 {"product", d.product},
                                 {"is_hub", hub}});
    }
  }
#else
  out["notes"].push_back("usb: built without libusb");
#endif
#ifdef TOONSTAGE_HAVE_V4L2
  {
    auto sys = dr::system_v4l2_syscalls();
    for (const auto& n : dr::v4l2_list_nodes(*sys))
      out["v4l2"].push_back({{"path", n.path},
                             {"card", n.card},
                             {"driver", n.driver},
                             {"bus", n.bus},
                             {"capture", n.capture}});
  }
#else
  out["notes"].push_back("v4l2: built without V4L2");
#endif
#ifdef TOONSTAGE_HAVE_ARAVIS
  for (const auto& c : dr::aravis_list_devices())
    out["aravis"].push_back({{"id", c.id},
                             {"vendor", c.vendor},
                             {"model", c.model},
                             {"serial", c.serial},
                             {"address", c.address},
                             {"protocol", c.protocol}});
#else
  out["notes"].push_back("aravis: built without Aravis");
#endif
  for (const auto& g : dr::gpio_list_chips())
    out["gpio_chips"].push_back(
        {{"name", g.name}, {"label", g.label}, {"lines", g.lines}, {"path", g.path}});
  json backends = json::array();
  for (const auto& b : toonstage::host::backends())
    backends.push_back({{"class", b.device_class},
                        {"name", b.name},
                        {"compiled_in", b.compiled_in},
                        {"simulated", b.simulated}});
  out["backends"] = backends;
  return out;
}

void print_text(const json& d) {
  auto section = [](const char* title, const json& items, auto line) {
    std::printf("%s: %s\n", title, items.empty() ? "none" : "");
    for (const auto& i : items) std::printf("  %s\n", line(i).c_str());
  };
  section("USB marker hubs", d["usb_hubs"], [](const json& i) {
    return i["id"].get<std::string>() + " bus " + std::to_string(i["bus"].get<int>()) +
           " address " + std::to_string(i["address"].get<int>()) +
           (i["serial"].get<std::string>().empty() ? ""
                                                   : " serial " + i["serial"].get<std::string>()) +
           (i["is_hub"].get<bool>() ? "" : " (not a hub)");
  });
  section("V4L2 nodes", d["v4l2"], [](const json& i) {
    return i["path"].get<std::string>() + "  " + i["card"].get<std::string>() + " (" +
           i["driver"].get<std::string>() +
           (i["capture"].get<bool>() ? ", capture" : ", no streaming capture") + ")";
  });
  section("Aravis cameras", d["aravis"], [](const json& i) {
    return i["id"].get<std::string>() + "  " + i["protocol"].get<std::string>() + " " +
           i["address"].get<std::string>();
  });
  section("GPIO chips", d["gpio_chips"], [](const json& i) {
    return i["name"].get<std::string>() + "  " + i["label"].get<std::string>() + " (" +
           std::to_string(i["lines"].get<unsigned>()) + " lines)";
  });
  for (const auto& n : d["notes"]) std::printf("note: %s\n", n.get<std::string>().c_str());
}

toonstage::cli::CommandRegistrar reg(
    "devices",
    "List the capture hardware present: USB marker hubs, V4L2 nodes, Aravis cameras, GPIO chips",
    [](CLI::App& sub) -> toonstage::cli::Runner {
      auto json_out = std::make_shared<bool>(false);
      auto all_usb = std::make_shared<bool>(false);
      sub.add_flag("--json", *json_out, "One JSON object (also lists the compiled-in backends)");
      sub.add_flag("--all-usb", *all_usb, "List every USB device, not only marker hubs");
      return [json_out, all_usb] {
        const json d = discover(*all_usb);
        if (*json_out) {
          std::printf("%s\n", d.dump(2).c_str());
        } else {
          print_text(d);
        }
        return 0;
      };
    });

}  // namespace
