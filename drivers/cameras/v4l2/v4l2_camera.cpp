#include "drivers/cameras/v4l2/v4l2_camera.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <thread>

#include "core/common/log.hpp"
#include "drivers/common/sequence.hpp"

namespace toonstage::drivers {
namespace {

auto logger() {
  return log::get("v4l2");
}

class SystemSyscalls final : public V4l2Syscalls {
 public:
  int open(const char* path, int flags) override { return ::open(path, flags | O_CLOEXEC); }
  int close(int fd) override { return ::close(fd); }
  int ioctl(int fd, unsigned long request, void* arg) override {
    int r;
    do r = ::ioctl(fd, request, arg);
    while (r == -1 && errno == EINTR);
    return r;
  }
  void* mmap(std::size_t length, int fd, off_t offset) override {
    return ::mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, offset);
  }
  int munmap(void* addr, std::size_t length) override { return ::munmap(addr, length); }
  int poll(pollfd* fds, nfds_t n, int timeout_ms) override { return ::poll(fds, n, timeout_ms); }
};

std::string fourcc_name(std::uint32_t f) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i)
    s[static_cast<std::size_t>(i)] = static_cast<char>((f >> (8 * i)) & 0xFF);
  return s;
}

Status errno_status(const std::string& what, int e) {
  const auto code = e == ENODEV || e == ENXIO   ? Status::Code::kDisconnected
                    : e == ENOENT               ? Status::Code::kNotFound
                    : e == EACCES || e == EPERM ? Status::Code::kPermission
                    : e == EBUSY                ? Status::Code::kBusy
                    : e == EINVAL               ? Status::Code::kInvalidArgument
                                                : Status::Code::kIo;
  return {code, what + ": " + std::strerror(e)};
}

}  // namespace

std::shared_ptr<V4l2Syscalls> system_v4l2_syscalls() {
  return std::make_shared<SystemSyscalls>();
}

struct V4l2Camera::Impl {
  V4l2Options options;
  std::shared_ptr<V4l2Syscalls> sys;
  HealthTracker health;
  SequenceTracker sequence;
  CameraCallback on_frame;
  int fd = -1;
  std::uint32_t fourcc = 0;
  std::uint32_t bytesperline = 0;
  struct Buffer {
    void* data = nullptr;
    std::size_t length = 0;
  };
  std::vector<Buffer> buffers;
  bool streaming = false;
  std::thread thread;
  std::mutex mutex;
  std::condition_variable cv;
  bool stop = false;
  DeviceInfo cached;
  std::uint64_t corrupt = 0;

  std::string where() const { return options.id + " (" + options.device + ")"; }

  Status xioctl(unsigned long req, void* arg, const char* name) {
    if (sys->ioctl(fd, req, arg) == 0) return Status::ok();
    return errno_status(where() + ": " + name, errno);
  }

  Status open_device() {
    fd = sys->open(options.device.c_str(), O_RDWR | O_NONBLOCK);
    if (fd < 0) {
      const int e = errno;
      Status s = errno_status(where() + ": open", e);
      if (e == ENOENT) s = {Status::Code::kNotFound, where() + ": no such V4L2 device node"};
      return s;
    }
    v4l2_capability cap{};
    if (Status s = xioctl(VIDIOC_QUERYCAP, &cap, "VIDIOC_QUERYCAP"); !s) {
      close_device();
      return s;
    }
    const std::uint32_t caps =
        (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING)) {
      close_device();
      return {Status::Code::kUnsupported,
              where() + ": not a video capture device with streaming I/O"};
    }
    std::lock_guard lock(mutex);
    cached.backend = "v4l2";
    cached.id = options.id;
    cached.model = reinterpret_cast<const char*>(cap.card);
    cached.details["driver"] = reinterpret_cast<const char*>(cap.driver);
    cached.details["bus"] = reinterpret_cast<const char*>(cap.bus_info);
    cached.firmware = std::to_string((cap.version >> 16) & 0xFF) + "." +
                      std::to_string((cap.version >> 8) & 0xFF) + "." +
                      std::to_string(cap.version & 0xFF);
    return Status::ok();
  }

  std::vector<std::uint32_t> formats() {
    std::vector<std::uint32_t> out;
    for (std::uint32_t i = 0; i < 64; ++i) {
      v4l2_fmtdesc d{};
      d.index = i;
      d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (sys->ioctl(fd, VIDIOC_ENUM_FMT, &d) != 0) break;
      out.push_back(d.pixelformat);
    }
    return out;
  }

  Status negotiate() {
    auto& st = options.settings;
    const auto offered = formats();
    auto has = [&](std::uint32_t f) {
      return std::find(offered.begin(), offered.end(), f) != offered.end();
    };
    std::vector<std::uint32_t> wanted;
    switch (st.format) {
      case stage::PixelFormat::kYuyv: wanted = {V4L2_PIX_FMT_YUYV}; break;
      case stage::PixelFormat::kMjpeg: wanted = {V4L2_PIX_FMT_MJPEG}; break;
      case stage::PixelFormat::kGray8: wanted = {V4L2_PIX_FMT_GREY}; break;
      case stage::PixelFormat::kBgr8:
        wanted = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG};
        break;  // decoded to BGR
    }
    fourcc = 0;
    for (auto f : wanted)
      if (has(f)) {
        fourcc = f;
        break;
      }
    if (!fourcc) {
      std::string list;
      for (auto f : offered) list += (list.empty() ? "" : ", ") + fourcc_name(f);
      return {Status::Code::kUnsupported, where() + ": pixel format " + to_string(st.format) +
                                              " not offered (device offers: " + list + ")"};
    }
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<std::uint32_t>(st.width);
    fmt.fmt.pix.height = static_cast<std::uint32_t>(st.height);
    fmt.fmt.pix.pixelformat = fourcc;
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    if (Status s = xioctl(VIDIOC_S_FMT, &fmt, "VIDIOC_S_FMT"); !s) return s;
    if (fmt.fmt.pix.pixelformat != fourcc)
      return {Status::Code::kUnsupported,
              where() + ": driver switched the format to " + fourcc_name(fmt.fmt.pix.pixelformat)};
    if (static_cast<int>(fmt.fmt.pix.width) != st.width ||
        static_cast<int>(fmt.fmt.pix.height) != st.height)
      logger()->warn("{}: asked {}x{}, driver gives {}x{}", where(), st.width, st.height,
                     fmt.fmt.pix.width, fmt.fmt.pix.height);
    if (fmt.fmt.pix.width == 0 || fmt.fmt.pix.height == 0 || fmt.fmt.pix.width > 16384 ||
        fmt.fmt.pix.height > 16384)
      return {Status::Code::kIo, where() + ": driver reports an implausible size"};
    st.width = static_cast<int>(fmt.fmt.pix.width);
    st.height = static_cast<int>(fmt.fmt.pix.height);
    bytesperline = fmt.fmt.pix.bytesperline;
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    parm.parm.capture.timeperframe.numerator = 1000;
    parm.parm.capture.timeperframe.denominator =
        static_cast<std::uint32_t>(std::lround(st.fps * 1000.0));
    if (sys->ioctl(fd, VIDIOC_S_PARM, &parm) == 0 && parm.parm.capture.timeperframe.numerator > 0)
      st.fps = static_cast<double>(parm.parm.capture.timeperframe.denominator) /
               parm.parm.capture.timeperframe.numerator;
    else
      logger()->info("{}: driver does not set the frame rate (VIDIOC_S_PARM)", where());
    return Status::ok();
  }

  Status start_streaming() {
    v4l2_requestbuffers req{};
    req.count = static_cast<std::uint32_t>(std::clamp(options.buffers, 2, 32));
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (Status s = xioctl(VIDIOC_REQBUFS, &req, "VIDIOC_REQBUFS"); !s) return s;
    if (req.count < 2)
      return {Status::Code::kIo, where() + ": driver granted fewer than 2 buffers"};
    buffers.assign(req.count, {});
    for (std::uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer b{};
      b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      b.memory = V4L2_MEMORY_MMAP;
      b.index = i;
      if (Status s = xioctl(VIDIOC_QUERYBUF, &b, "VIDIOC_QUERYBUF"); !s) return s;
      void* p = sys->mmap(b.length, fd, static_cast<off_t>(b.m.offset));
      if (p == MAP_FAILED) return errno_status(where() + ": mmap", errno);
      buffers[i] = {p, b.length};
      if (Status s = xioctl(VIDIOC_QBUF, &b, "VIDIOC_QBUF"); !s) return s;
    }
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Status s = xioctl(VIDIOC_STREAMON, &type, "VIDIOC_STREAMON"); !s) return s;
    streaming = true;
    return Status::ok();
  }

  void close_device() {
    if (fd < 0) return;
    if (streaming) {
      int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      sys->ioctl(fd, VIDIOC_STREAMOFF, &type);
      streaming = false;
    }
    const bool had_buffers = !buffers.empty();
    for (auto& b : buffers)
      if (b.data) sys->munmap(b.data, b.length);
    buffers.clear();
    if (had_buffers) {
      v4l2_requestbuffers req{};  // count 0: release the driver's buffers
      req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      req.memory = V4L2_MEMORY_MMAP;
      sys->ioctl(fd, VIDIOC_REQBUFS, &req);
    }
    sys->close(fd);
    fd = -1;
  }

  bool decode(const std::uint8_t* data, std::size_t used, cv::Mat& out) {
    const int w = options.settings.width, h = options.settings.height;
    switch (fourcc) {
      case V4L2_PIX_FMT_YUYV: {
        const std::size_t stride = bytesperline ? bytesperline : static_cast<std::size_t>(w) * 2;
        if (used < stride * static_cast<std::size_t>(h)) return false;
        cv::cvtColor(cv::Mat(h, w, CV_8UC2, const_cast<std::uint8_t*>(data), stride), out,
                     cv::COLOR_YUV2BGR_YUYV);
        return true;
      }
      case V4L2_PIX_FMT_GREY: {
        const std::size_t stride = bytesperline ? bytesperline : static_cast<std::size_t>(w);
        if (used < stride * static_cast<std::size_t>(h)) return false;
        cv::Mat(h, w, CV_8UC1, const_cast<std::uint8_t*>(data), stride).copyTo(out);
        if (options.settings.format == stage::PixelFormat::kBgr8)
          cv::cvtColor(out, out, cv::COLOR_GRAY2BGR);
        return true;
      }
      case V4L2_PIX_FMT_MJPEG: {
        if (used < 4) return false;
        cv::Mat jpeg(1, static_cast<int>(used), CV_8UC1, const_cast<std::uint8_t*>(data));
        out = cv::imdecode(jpeg, options.settings.format == stage::PixelFormat::kGray8
                                     ? cv::IMREAD_GRAYSCALE
                                     : cv::IMREAD_COLOR);
        return !out.empty() && out.cols == w && out.rows == h;
      }
    }
    return false;
  }

  // One poll + DQBUF round. Returns kDisconnected on unplug.
  Status pump() {
    pollfd p{fd, POLLIN, 0};
    const int r = sys->poll(&p, 1, 100);
    if (r < 0) {
      if (errno == EINTR) return Status::ok();
      return errno_status(where() + ": poll", errno);
    }
    if (r == 0) return Status::ok();
    if (p.revents & (POLLERR | POLLHUP | POLLNVAL))
      return {Status::Code::kDisconnected, where() + ": device gone (poll)"};
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    if (sys->ioctl(fd, VIDIOC_DQBUF, &b) != 0) {
      if (errno == EAGAIN) return Status::ok();
      return errno_status(where() + ": VIDIOC_DQBUF", errno);
    }
    const stage::Nanos receipt = stage::monotonic_now_ns();
    if (b.index >= buffers.size())
      return {Status::Code::kIo, where() + ": driver returned buffer index out of range"};
    const auto seq = sequence.observe(b.sequence);
    if (seq.verdict == SequenceTracker::Verdict::kGap) health.add_drops(seq.missed);
    auto f = std::make_shared<stage::CameraFrame>();
    f->camera = options.id;
    f->sequence = b.sequence;
    f->device_time_ns =
        static_cast<stage::Nanos>(b.timestamp.tv_sec) * 1'000'000'000 + b.timestamp.tv_usec * 1000;
    f->host_receipt_ns = receipt;
    const std::size_t used = std::min<std::size_t>(b.bytesused, buffers[b.index].length);
    bool ok = false;
    if (b.flags & V4L2_BUF_FLAG_ERROR) {
      ++corrupt;
      health.add_counter("corrupt_frames");
      health.on_error(where() + ": frame " + std::to_string(b.sequence) +
                      " flagged corrupt by the driver");
    } else if (seq.deliver()) {
      ok = decode(static_cast<const std::uint8_t*>(buffers[b.index].data), used, f->image);
      if (!ok) {
        health.add_counter("undecodable_frames");
        health.on_error(where() + ": frame " + std::to_string(b.sequence) +
                        " could not be decoded (" + std::to_string(used) + " bytes)");
      }
    }
    // Back to the driver before the callback: the decoded image is our own copy.
    if (Status s = xioctl(VIDIOC_QBUF, &b, "VIDIOC_QBUF"); !s) return s;
    if (ok) {
      health.on_frame(receipt);
      if (on_frame) {
        try {
          on_frame(std::move(f));
        } catch (const std::exception& e) {
          health.on_error(std::string("frame callback threw: ") + e.what());
        }
      }
    }
    return Status::ok();
  }

  bool stopping() {
    std::lock_guard lock(mutex);
    return stop;
  }

  void run() {
    while (!stopping()) {
      Status s = pump();
      if (s) continue;
      logger()->warn("{}; reconnecting", s.message());
      health.on_error(s.message());
      health.set_state(DeviceState::kReconnecting);
      close_device();
      options.backoff.reset();
      while (!stopping()) {
        {
          std::unique_lock lock(mutex);
          if (cv.wait_for(lock, options.backoff.next(), [&] { return stop; })) break;
        }
        Status c = open_device();
        if (c) c = negotiate();
        if (c) c = start_streaming();
        if (c) {
          sequence.reset();
          health.add_reconnect();
          health.set_state(DeviceState::kStreaming);
          logger()->info("{}: reconnected", where());
          break;
        }
        logger()->debug("{}: reconnect failed: {}", where(), c.message());
        close_device();
      }
    }
  }
};

V4l2Camera::V4l2Camera(V4l2Options options, std::shared_ptr<V4l2Syscalls> sys)
    : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
  impl_->sys = std::move(sys);
}

V4l2Camera::~V4l2Camera() {
  close();
}

const std::string& V4l2Camera::id() const {
  return impl_->options.id;
}
const CameraSettings& V4l2Camera::settings() const {
  return impl_->options.settings;
}

Status V4l2Camera::open() {
  if (impl_->fd >= 0) return Status::ok();
  Status s = impl_->open_device();
  if (s) s = impl_->negotiate();
  if (!s) {
    impl_->close_device();
    impl_->health.on_error(s.message());
    return s;
  }
  impl_->health.set_state(DeviceState::kOpen);
  return s;
}

Status V4l2Camera::configure(const CameraSettings& settings) {
  if (impl_->thread.joinable()) return {Status::Code::kBusy, id() + ": configure while streaming"};
  if (settings.trigger != CameraTrigger::kFreeRun)
    return {Status::Code::kUnsupported,
            id() + ": V4L2 has no standard trigger control; use free-run"};
  impl_->options.settings = settings;
  if (impl_->fd < 0) return Status::ok();
  return impl_->negotiate();
}

Status V4l2Camera::start(CameraCallback on_frame) {
  if (impl_->thread.joinable()) return {Status::Code::kBusy, id() + ": already started"};
  if (Status s = open(); !s) return s;
  impl_->on_frame = std::move(on_frame);
  impl_->sequence.reset();
  if (Status s = impl_->start_streaming(); !s) {
    impl_->health.on_error(s.message());
    return s;
  }
  {
    std::lock_guard lock(impl_->mutex);
    impl_->stop = false;
  }
  impl_->health.set_state(DeviceState::kStreaming);
  impl_->thread = std::thread([this] { impl_->run(); });
  return Status::ok();
}

void V4l2Camera::stop() {
  if (!impl_->thread.joinable()) return;
  {
    std::lock_guard lock(impl_->mutex);
    impl_->stop = true;
  }
  impl_->cv.notify_all();
  impl_->thread.join();
  if (impl_->fd >= 0 && impl_->streaming) {
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    impl_->sys->ioctl(impl_->fd, VIDIOC_STREAMOFF, &type);
    impl_->streaming = false;
    for (auto& b : impl_->buffers)
      if (b.data) impl_->sys->munmap(b.data, b.length);
    impl_->buffers.clear();
  }
  impl_->health.set_state(impl_->fd >= 0 ? DeviceState::kOpen : DeviceState::kClosed);
}

void V4l2Camera::close() {
  stop();
  impl_->close_device();
  impl_->health.set_state(DeviceState::kClosed);
}

Health V4l2Camera::health() const {
  Health h = impl_->health.snapshot();
  h.late = impl_->sequence.late();
  h.duplicates = impl_->sequence.duplicates();
  return h;
}

DeviceInfo V4l2Camera::info() const {
  std::lock_guard lock(impl_->mutex);
  DeviceInfo d = impl_->cached;
  d.backend = "v4l2";
  d.id = impl_->options.id;
  d.details["device"] = impl_->options.device;
  d.details["fourcc"] = impl_->fourcc ? fourcc_name(impl_->fourcc) : "";
  d.details["size"] = std::to_string(impl_->options.settings.width) + "x" +
                      std::to_string(impl_->options.settings.height);
  d.details["fps"] = std::to_string(impl_->options.settings.fps);
  return d;
}

std::vector<V4l2NodeEntry> v4l2_list_nodes(V4l2Syscalls& sys, const std::string& dev_dir) {
  std::vector<V4l2NodeEntry> out;
  std::error_code ec;
  std::vector<std::string> paths;
  for (const auto& e : std::filesystem::directory_iterator(dev_dir, ec)) {
    const auto name = e.path().filename().string();
    if (name.rfind("video", 0) == 0) paths.push_back(e.path().string());
  }
  std::sort(paths.begin(), paths.end());
  for (const auto& p : paths) {
    V4l2NodeEntry n;
    n.path = p;
    const int fd = sys.open(p.c_str(), O_RDWR | O_NONBLOCK);
    if (fd >= 0) {
      v4l2_capability cap{};
      if (sys.ioctl(fd, VIDIOC_QUERYCAP, &cap) == 0) {
        n.card = reinterpret_cast<const char*>(cap.card);
        n.driver = reinterpret_cast<const char*>(cap.driver);
        n.bus = reinterpret_cast<const char*>(cap.bus_info);
        const std::uint32_t caps =
            (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
        n.capture = (caps & V4L2_CAP_VIDEO_CAPTURE) && (caps & V4L2_CAP_STREAMING);
      }
      sys.close(fd);
    }
    out.push_back(n);
  }
  return out;
}

}  // namespace toonstage::drivers
