#include "drivers/cameras/aravis/aravis_camera.hpp"

#include <arv.h>

#include <opencv2/imgproc.hpp>

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "core/common/log.hpp"
#include "drivers/common/sequence.hpp"

namespace toonstage::drivers {
namespace {

auto logger() {
  return log::get("aravis");
}

// Takes a GError: its message (and frees it), or "" when there was none.
std::string take(GError*& e) {
  if (!e) return {};
  std::string m = e->message ? e->message : "unknown error";
  g_clear_error(&e);
  return m;
}

template <typename T>
struct GObjectDeleter {
  void operator()(T* p) const {
    if (p) g_object_unref(p);
  }
};
using CameraPtr = std::unique_ptr<ArvCamera, GObjectDeleter<ArvCamera>>;
using StreamPtr = std::unique_ptr<ArvStream, GObjectDeleter<ArvStream>>;

}  // namespace

struct AravisCamera::Impl {
  AravisOptions options;
  HealthTracker health;
  SequenceTracker sequence;
  CameraCallback on_frame;
  CameraPtr camera;
  StreamPtr stream;
  gulong control_lost_handler = 0;
  std::atomic<bool> control_lost{false};
  std::thread thread;
  std::mutex mutex;  // camera/stream pointers vs software_trigger() and info()
  std::condition_variable cv;
  bool stop = false;
  DeviceInfo cached_info;
  std::uint64_t incomplete = 0;
  std::uint64_t lost_packets_base = 0, resent_base = 0;  // from streams closed by a reconnect

  static void on_control_lost(ArvDevice*, gpointer self) {
    static_cast<Impl*>(self)->control_lost = true;
  }

  Status fail(Status::Code code, const std::string& what) {
    const std::string m = options.id + ": " + what;
    health.on_error(m);
    return {code, m};
  }

  Status open_camera() {
    GError* err = nullptr;
    ArvCamera* cam =
        arv_camera_new(options.device.empty() ? nullptr : options.device.c_str(), &err);
    if (!cam) {
      const std::string why = take(err);
      return fail(Status::Code::kNotFound,
                  "no Aravis camera '" +
                      (options.device.empty() ? std::string("(first)") : options.device) + "'" +
                      (why.empty() ? "" : ": " + why));
    }
    camera.reset(cam);
    control_lost = false;
    control_lost_handler = g_signal_connect(arv_camera_get_device(cam), "control-lost",
                                            G_CALLBACK(&Impl::on_control_lost), this);
    DeviceInfo d;
    d.backend = "aravis";
    d.id = options.id;
    auto str = [&](const char* (*fn)(ArvCamera*, GError**)) {
      const char* s = fn(cam, &err);
      take(err);
      return std::string(s ? s : "");
    };
    d.model = str(arv_camera_get_vendor_name) + " " + str(arv_camera_get_model_name);
    d.serial = str(arv_camera_get_device_serial_number);
    d.details["device_id"] = str(arv_camera_get_device_id);
    d.details["protocol"] = arv_camera_is_gv_device(cam) ? "GigE Vision" : "USB3 Vision";
    {
      std::lock_guard lock(mutex);
      cached_info = d;
    }
    return apply_settings();
  }

  Status apply_settings() {
    ArvCamera* cam = camera.get();
    GError* err = nullptr;
    auto& st = options.settings;
    ArvPixelFormat pf = ARV_PIXEL_FORMAT_MONO_8;
    switch (st.format) {
      case stage::PixelFormat::kGray8: pf = ARV_PIXEL_FORMAT_MONO_8; break;
      case stage::PixelFormat::kBgr8: pf = ARV_PIXEL_FORMAT_BGR_8_PACKED; break;
      case stage::PixelFormat::kYuyv: pf = ARV_PIXEL_FORMAT_YUV_422_YUYV_PACKED; break;
      case stage::PixelFormat::kMjpeg:
        return fail(Status::Code::kUnsupported, "GenICam cameras do not send MJPEG");
    }
    arv_camera_set_pixel_format(cam, pf, &err);
    if (err &&
        st.format == stage::PixelFormat::kBgr8) {  // many colour cameras only do RGB or Bayer
      take(err);
      for (ArvPixelFormat alt : {ARV_PIXEL_FORMAT_RGB_8_PACKED, ARV_PIXEL_FORMAT_BAYER_RG_8,
                                 ARV_PIXEL_FORMAT_BAYER_GR_8}) {
        arv_camera_set_pixel_format(cam, alt, &err);
        if (!err) break;
        take(err);
      }
      if (!err && arv_camera_get_pixel_format(cam, nullptr) == ARV_PIXEL_FORMAT_MONO_8)
        err = g_error_new_literal(g_quark_from_static_string("toonstage"), 1, "mono only");
    }
    if (err) {
      guint n = 0;
      const char** names = arv_camera_dup_available_pixel_formats_as_strings(cam, &n, nullptr);
      std::string avail;
      for (guint i = 0; names && i < n; ++i) avail += (i ? ", " : "") + std::string(names[i]);
      g_free(names);
      return fail(Status::Code::kUnsupported, std::string("pixel format ") + to_string(st.format) +
                                                  ": " + take(err) + " (camera offers: " + avail +
                                                  ")");
    }
    arv_camera_set_region(cam, 0, 0, st.width, st.height, &err);
    if (err)
      return fail(Status::Code::kInvalidArgument, "region " + std::to_string(st.width) + "x" +
                                                      std::to_string(st.height) + ": " + take(err));
    gint x, y, w, h;
    arv_camera_get_region(cam, &x, &y, &w, &h, &err);
    take(err);
    st.width = w;
    st.height = h;
    if (st.exposure_us > 0) {
      arv_camera_set_exposure_time(cam, st.exposure_us, &err);
      if (err) return fail(Status::Code::kInvalidArgument, "exposure: " + take(err));
    }
    switch (st.trigger) {
      case CameraTrigger::kFreeRun:
        arv_camera_clear_triggers(cam, &err);
        take(err);  // cameras without trigger support: nothing to clear
        arv_camera_set_frame_rate(cam, st.fps, &err);
        if (err) return fail(Status::Code::kInvalidArgument, "frame rate: " + take(err));
        st.fps = arv_camera_get_frame_rate(cam, nullptr);
        break;
      case CameraTrigger::kSoftware:
        arv_camera_set_trigger(cam, "Software", &err);
        if (err) return fail(Status::Code::kUnsupported, "software trigger: " + take(err));
        break;
      case CameraTrigger::kHardware:
        arv_camera_set_trigger(cam, st.trigger_line.c_str(), &err);
        if (err)
          return fail(Status::Code::kUnsupported, "trigger " + st.trigger_line + ": " + take(err));
        break;
    }
    arv_camera_set_acquisition_mode(cam, ARV_ACQUISITION_MODE_CONTINUOUS, &err);
    if (err) return fail(Status::Code::kIo, "acquisition mode: " + take(err));
    if (arv_camera_is_gv_device(cam) && options.packet_size > 0) {
      arv_camera_gv_set_packet_size(cam, options.packet_size, &err);
      if (err) return fail(Status::Code::kInvalidArgument, "packet size: " + take(err));
    }
    return Status::ok();
  }

  Status start_stream() {
    GError* err = nullptr;
    ArvStream* s = arv_camera_create_stream(camera.get(), nullptr, nullptr, &err);
    if (!s) return fail(Status::Code::kIo, "stream: " + take(err));
    stream.reset(s);
    if (ARV_IS_GV_STREAM(s))
      g_object_set(s, "packet-resend",
                   options.packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS
                                         : ARV_GV_STREAM_PACKET_RESEND_NEVER,
                   nullptr);
    const guint payload = arv_camera_get_payload(camera.get(), &err);
    if (err) return fail(Status::Code::kIo, "payload: " + take(err));
    for (int i = 0; i < std::max(2, options.buffers); ++i)
      arv_stream_push_buffer(s, arv_buffer_new(payload, nullptr));
    arv_camera_start_acquisition(camera.get(), &err);
    if (err) return fail(Status::Code::kIo, "start acquisition: " + take(err));
    return Status::ok();
  }

  void close_camera() {
    if (stream) {
      guint64 resent = 0, missing = 0;
      if (ARV_IS_GV_STREAM(stream.get()))
        arv_gv_stream_get_statistics(ARV_GV_STREAM(stream.get()), &resent, &missing);
      lost_packets_base += missing;
      resent_base += resent;
    }
    if (camera) {
      GError* err = nullptr;
      if (stream) arv_camera_stop_acquisition(camera.get(), &err);
      take(err);
      if (control_lost_handler)
        g_signal_handler_disconnect(arv_camera_get_device(camera.get()), control_lost_handler);
      control_lost_handler = 0;
    }
    std::lock_guard lock(mutex);
    stream.reset();
    camera.reset();
  }

  // Converts one completed buffer; false if its layout is not what was negotiated.
  bool convert(ArvBuffer* b, cv::Mat& out) {
    size_t size = 0;
    const void* data = arv_buffer_get_image_data(b, &size);
    const int w = arv_buffer_get_image_width(b), h = arv_buffer_get_image_height(b);
    const ArvPixelFormat pf = arv_buffer_get_image_pixel_format(b);
    if (!data || w <= 0 || h <= 0) return false;
    const auto need = [&](std::size_t bpp) {
      return size >= static_cast<std::size_t>(w) * h * bpp;
    };
    void* p = const_cast<void*>(data);
    switch (pf) {
      case ARV_PIXEL_FORMAT_MONO_8:
        if (!need(1)) return false;
        out = cv::Mat(h, w, CV_8UC1, p).clone();
        return true;
      case ARV_PIXEL_FORMAT_BGR_8_PACKED:
        if (!need(3)) return false;
        out = cv::Mat(h, w, CV_8UC3, p).clone();
        return true;
      case ARV_PIXEL_FORMAT_RGB_8_PACKED:
        if (!need(3)) return false;
        cv::cvtColor(cv::Mat(h, w, CV_8UC3, p), out, cv::COLOR_RGB2BGR);
        return true;
      case ARV_PIXEL_FORMAT_BAYER_RG_8:
        if (!need(1)) return false;
        cv::cvtColor(cv::Mat(h, w, CV_8UC1, p), out,
                     cv::COLOR_BayerBG2BGR);  // OpenCV names it by the 2nd row
        return true;
      case ARV_PIXEL_FORMAT_BAYER_GR_8:
        if (!need(1)) return false;
        cv::cvtColor(cv::Mat(h, w, CV_8UC1, p), out, cv::COLOR_BayerGB2BGR);
        return true;
      case ARV_PIXEL_FORMAT_YUV_422_YUYV_PACKED:
        if (!need(2)) return false;
        cv::cvtColor(cv::Mat(h, w, CV_8UC2, p), out, cv::COLOR_YUV2BGR_YUYV);
        return true;
      default: return false;
    }
  }

  void update_counters() {
    if (!stream) return;
    guint64 completed = 0, failures = 0, underruns = 0;
    arv_stream_get_statistics(stream.get(), &completed, &failures, &underruns);
    health.set_counter("stream_failures", failures);
    health.set_counter("underruns", underruns);
    health.set_counter("incomplete_frames", incomplete);
    if (ARV_IS_GV_STREAM(stream.get())) {
      guint64 resent = 0, missing = 0;
      arv_gv_stream_get_statistics(ARV_GV_STREAM(stream.get()), &resent, &missing);
      health.set_counter("lost_packets", lost_packets_base + missing);
      health.set_counter("resent_packets", resent_base + resent);
    }
  }

  bool wait_unless_stopped(std::chrono::milliseconds d) {
    std::unique_lock lock(mutex);
    return !cv.wait_for(lock, d, [&] { return stop; });
  }
  bool stopping() {
    std::lock_guard lock(mutex);
    return stop;
  }

  void run() {
    auto last_frame = std::chrono::steady_clock::now();
    while (!stopping()) {
      ArvBuffer* b = arv_stream_timeout_pop_buffer(stream.get(), 100'000);
      const auto now = std::chrono::steady_clock::now();
      bool lost = control_lost.load();
      if (b) {
        const ArvBufferStatus status = arv_buffer_get_status(b);
        if (status == ARV_BUFFER_STATUS_SUCCESS) {
          last_frame = now;
          const auto seq = sequence.observe(arv_buffer_get_frame_id(b));
          if (seq.verdict == SequenceTracker::Verdict::kGap) health.add_drops(seq.missed);
          auto f = std::make_shared<stage::CameraFrame>();
          f->camera = options.id;
          f->sequence = arv_buffer_get_frame_id(b);
          f->device_time_ns = static_cast<std::int64_t>(arv_buffer_get_timestamp(b));
          f->host_receipt_ns = stage::monotonic_now_ns();
          const bool ok = seq.deliver() && convert(b, f->image);
          arv_stream_push_buffer(stream.get(), b);
          if (ok) {
            health.on_frame(f->host_receipt_ns);
            if (on_frame) {
              try {
                on_frame(std::move(f));
              } catch (const std::exception& e) {
                health.on_error(std::string("frame callback threw: ") + e.what());
              }
            }
          } else if (seq.deliver()) {
            health.on_error(options.id + ": buffer with unexpected layout");
          }
        } else {
          // Missing packets, timeout, size mismatch: the frame is lost (counted, logged at debug).
          ++incomplete;
          health.add_drops(1);
          sequence.observe(arv_buffer_get_frame_id(b));  // its id is known: not a gap later
          logger()->debug("{}: incomplete buffer (status {})", options.id,
                          static_cast<int>(status));
          arv_stream_push_buffer(stream.get(), b);
        }
        update_counters();
      }
      if (options.settings.trigger == CameraTrigger::kFreeRun &&
          now - last_frame > options.stall_timeout)
        lost = true;
      if (!lost) continue;
      const std::string why =
          control_lost ? "control lost"
                       : "no frame for " + std::to_string(options.stall_timeout.count()) + " ms";
      logger()->warn("{}: {}; reconnecting", options.id, why);
      health.on_error(options.id + ": " + why);
      health.set_state(DeviceState::kReconnecting);
      close_camera();
      options.backoff.reset();
      while (!stopping()) {
        if (!wait_unless_stopped(options.backoff.next())) break;
        Status s = open_camera();
        if (s) s = start_stream();
        if (s) {
          sequence.reset();
          health.add_reconnect();
          health.set_state(DeviceState::kStreaming);
          last_frame = std::chrono::steady_clock::now();
          logger()->info("{}: reconnected", options.id);
          break;
        }
        close_camera();
      }
    }
  }
};

AravisCamera::AravisCamera(AravisOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
}

AravisCamera::~AravisCamera() {
  close();
}

const std::string& AravisCamera::id() const {
  return impl_->options.id;
}
const CameraSettings& AravisCamera::settings() const {
  return impl_->options.settings;
}

Status AravisCamera::open() {
  if (impl_->camera) return Status::ok();
  Status s = impl_->open_camera();
  if (!s) {
    impl_->close_camera();
    return s;
  }
  impl_->health.set_state(DeviceState::kOpen);
  logger()->info("{}: opened {} ({})", id(), impl_->cached_info.model, impl_->cached_info.serial);
  return s;
}

Status AravisCamera::configure(const CameraSettings& settings) {
  if (impl_->thread.joinable()) return {Status::Code::kBusy, id() + ": configure while streaming"};
  impl_->options.settings = settings;
  if (!impl_->camera) return Status::ok();
  return impl_->apply_settings();
}

Status AravisCamera::start(CameraCallback on_frame) {
  if (impl_->thread.joinable()) return {Status::Code::kBusy, id() + ": already started"};
  if (Status s = open(); !s) return s;
  impl_->on_frame = std::move(on_frame);
  impl_->sequence.reset();
  if (Status s = impl_->start_stream(); !s) return s;
  {
    std::lock_guard lock(impl_->mutex);
    impl_->stop = false;
  }
  impl_->health.set_state(DeviceState::kStreaming);
  impl_->thread = std::thread([this] { impl_->run(); });
  return Status::ok();
}

void AravisCamera::stop() {
  if (!impl_->thread.joinable()) return;
  {
    std::lock_guard lock(impl_->mutex);
    impl_->stop = true;
  }
  impl_->cv.notify_all();
  impl_->thread.join();
  if (impl_->camera && impl_->stream) {
    GError* err = nullptr;
    arv_camera_stop_acquisition(impl_->camera.get(), &err);
    take(err);
    impl_->update_counters();
    impl_->stream.reset();
  }
  impl_->health.set_state(impl_->camera ? DeviceState::kOpen : DeviceState::kClosed);
}

void AravisCamera::close() {
  stop();
  impl_->close_camera();
  impl_->health.set_state(DeviceState::kClosed);
}

Status AravisCamera::software_trigger() {
  std::lock_guard lock(impl_->mutex);
  if (!impl_->camera) return {Status::Code::kDisconnected, id() + ": not open"};
  if (impl_->options.settings.trigger != CameraTrigger::kSoftware)
    return {Status::Code::kInvalidArgument, id() + ": not in software trigger mode"};
  GError* err = nullptr;
  arv_camera_software_trigger(impl_->camera.get(), &err);
  if (err) return {Status::Code::kIo, id() + ": software trigger: " + take(err)};
  return Status::ok();
}

Health AravisCamera::health() const {
  Health h = impl_->health.snapshot();
  h.late = impl_->sequence.late();
  h.duplicates = impl_->sequence.duplicates();
  return h;
}

DeviceInfo AravisCamera::info() const {
  std::lock_guard lock(impl_->mutex);
  DeviceInfo d = impl_->cached_info;
  d.backend = "aravis";
  d.id = impl_->options.id;
  const auto& st = impl_->options.settings;
  d.details["size"] = std::to_string(st.width) + "x" + std::to_string(st.height);
  d.details["fps"] = std::to_string(st.fps);
  d.details["pixel_format"] = to_string(st.format);
  d.details["trigger"] = to_string(st.trigger);
  return d;
}

std::vector<AravisDeviceEntry> aravis_list_devices() {
  arv_update_device_list();
  std::vector<AravisDeviceEntry> out;
  const unsigned n = arv_get_n_devices();
  auto s = [](const char* p) { return std::string(p ? p : ""); };
  for (unsigned i = 0; i < n; ++i)
    out.push_back({s(arv_get_device_id(i)), s(arv_get_device_vendor(i)), s(arv_get_device_model(i)),
                   s(arv_get_device_serial_nbr(i)), s(arv_get_device_address(i)),
                   s(arv_get_device_protocol(i))});
  return out;
}

}  // namespace toonstage::drivers
