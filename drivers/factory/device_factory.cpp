#include "drivers/factory/device_factory.hpp"

#include "drivers/markers/hub/hub_source.hpp"
#include "drivers/markers/hub/hub_transport.hpp"
#include "drivers/markers/playback/playback_source.hpp"
#ifdef TOONSTAGE_HAVE_LIBUSB
#include "drivers/markers/hub/usb_transport.hpp"
#endif
#ifdef TOONSTAGE_HAVE_V4L2
#include "drivers/cameras/v4l2/v4l2_camera.hpp"
#endif
#ifdef TOONSTAGE_HAVE_ARAVIS
#include "drivers/cameras/aravis/aravis_camera.hpp"
#endif

namespace toonstage::drivers {
namespace {

Status not_built(const std::string& backend, const char* option) {
  return {Status::Code::kUnsupported,
          "backend '" + backend + "' is not compiled in (configure with -D" + option + "=ON)"};
}

}  // namespace

Status make_marker_source(const MarkerSourceSpec& spec, std::unique_ptr<MarkerSource>* out) {
  if (spec.backend == "usb-hub") {
    HubSourceOptions ho;
    ho.id = spec.id;
    ho.backend = spec.backend;
    ho.settings = spec.settings;
    if (!spec.device.empty() && spec.device.front() == '/') {
      *out = std::make_unique<HubMarkerSource>(
          std::make_unique<hub::FdTransport>(hub::serial_opener(spec.device),
                                             "serial " + spec.device),
          ho);
      return Status::ok();
    }
#ifdef TOONSTAGE_HAVE_LIBUSB
    hub::UsbHubOptions uo;
    if (!hub::parse_usb_device_spec(spec.device, &uo))
      return {Status::Code::kInvalidArgument,
              spec.id + ": device '" + spec.device +
                  "' is neither VID:PID (hex), a serial number nor a tty path"};
    *out = std::make_unique<HubMarkerSource>(
        std::make_unique<hub::UsbTransport>(uo, hub::make_libusb_api(uo.vid, uo.pid)), ho);
    return Status::ok();
#else
    return not_built(spec.backend, "TOONSTAGE_WITH_LIBUSB");
#endif
  }
  if (spec.backend == "c3d-playback" || spec.backend == "bvh-playback") {
    PlaybackOptions po;
    po.id = spec.id;
    po.backend = spec.backend;
    po.file = spec.file;
    po.loop = spec.loop;
    po.realtime = spec.realtime;
    po.max_frames = spec.max_frames;
    auto src = std::make_unique<PlaybackMarkerSource>(po);
    MarkerSettings st = spec.settings;
    st.trigger = MarkerTrigger::kFreeRun;
    if (Status s = src->configure(st); !s) return s;
    *out = std::move(src);
    return Status::ok();
  }
  return {Status::Code::kInvalidArgument, spec.id + ": unknown marker backend '" + spec.backend +
                                              "' (usb-hub, c3d-playback, bvh-playback)"};
}

Status make_camera(const CameraSpec& spec, std::unique_ptr<CameraDevice>* out) {
  if (spec.backend == "v4l2") {
#ifdef TOONSTAGE_HAVE_V4L2
    V4l2Options o;
    o.id = spec.id;
    o.device = spec.device.empty() ? "/dev/video0" : spec.device;
    o.settings = spec.settings;
    *out = std::make_unique<V4l2Camera>(o);
    return Status::ok();
#else
    return not_built(spec.backend, "TOONSTAGE_WITH_V4L2");
#endif
  }
  if (spec.backend == "aravis") {
#ifdef TOONSTAGE_HAVE_ARAVIS
    AravisOptions o;
    o.id = spec.id;
    o.device = spec.device;
    o.settings = spec.settings;
    *out = std::make_unique<AravisCamera>(o);
    return Status::ok();
#else
    return not_built(spec.backend, "TOONSTAGE_WITH_ARAVIS");
#endif
  }
  return {Status::Code::kInvalidArgument,
          spec.id + ": unknown camera backend '" + spec.backend + "' (v4l2, aravis)"};
}

Status make_sync_line(const SyncSpec& spec, std::unique_ptr<SyncLine>* out) {
  if (spec.backend == "gpiod") {
    GpioSyncOptions o;
    o.id = spec.id;
    o.chip = spec.chip;
    o.line = spec.line;
    o.settings = spec.settings;
    auto api = make_libgpiod_line();
    if (!api) return not_built(spec.backend, "TOONSTAGE_WITH_GPIOD");
    *out = std::make_unique<GpioSyncLine>(o, std::move(api));
    return Status::ok();
  }
  return {Status::Code::kInvalidArgument,
          spec.id + ": unknown sync backend '" + spec.backend + "' (gpiod)"};
}

Status make_surface_source(const std::string& backend, const SurfacePlaybackOptions& options,
                           std::unique_ptr<SurfaceSource>* out) {
  if (backend != "surface-playback")
    return {Status::Code::kInvalidArgument,
            options.id + ": unknown surface backend '" + backend + "' (surface-playback)"};
  *out = std::make_unique<SurfacePlayback>(options);
  return Status::ok();
}

std::vector<BackendInfo> backends() {
  bool usb = false, v4l2 = false, aravis = false;
#ifdef TOONSTAGE_HAVE_LIBUSB
  usb = true;
#endif
#ifdef TOONSTAGE_HAVE_V4L2
  v4l2 = true;
#endif
#ifdef TOONSTAGE_HAVE_ARAVIS
  aravis = true;
#endif
  const bool gpiod = make_libgpiod_line() != nullptr;
  return {{"markers", "usb-hub", usb, false},          {"markers", "c3d-playback", true, false},
          {"markers", "bvh-playback", true, false},    {"cameras", "v4l2", v4l2, false},
          {"cameras", "aravis", aravis, false},        {"sync", "gpiod", gpiod, false},
          {"surface", "surface-playback", true, false}};
}

bool is_backend(std::string_view device_class, std::string_view name) {
  for (const auto& b : backends())
    if (b.device_class == device_class && b.name == name) return true;
  return false;
}

}  // namespace toonstage::drivers
