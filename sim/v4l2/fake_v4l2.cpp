#include "sim/v4l2/fake_v4l2.hpp"

#include <linux/videodev2.h>
#include <sys/mman.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <thread>

namespace toonstage::sim {
namespace {

constexpr std::size_t kBufferStride = 1u << 24;  // mmap offset = index * stride (like a cookie)

void bgr_to_yuyv(const cv::Mat& bgr, std::uint8_t* out, std::size_t stride) {
  cv::Mat yuv;
  cv::cvtColor(bgr, yuv, cv::COLOR_BGR2YUV);
  for (int y = 0; y < yuv.rows; ++y) {
    const auto* p = yuv.ptr<cv::Vec3b>(y);
    std::uint8_t* o = out + static_cast<std::size_t>(y) * stride;
    for (int x = 0; x + 1 < yuv.cols; x += 2) {
      o[2 * x + 0] = p[x][0];
      o[2 * x + 1] = static_cast<std::uint8_t>((p[x][1] + p[x + 1][1]) / 2);
      o[2 * x + 2] = p[x + 1][0];
      o[2 * x + 3] = static_cast<std::uint8_t>((p[x][2] + p[x + 1][2]) / 2);
    }
  }
}

}  // namespace

FakeV4l2Device::FakeV4l2Device(FakeV4l2Options options)
    : options_(std::move(options)), fps_(options_.fps) {
  if (options_.formats.empty())
    options_.formats = {V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_GREY};
  fourcc_ = options_.formats.front();
}

FakeV4l2Device::~FakeV4l2Device() = default;

int FakeV4l2Device::fail(int e) const {
  errno = e;
  return -1;
}

int FakeV4l2Device::open(const char* path, int) {
  std::lock_guard lock(mutex_);
  if (!present_ || options_.path != path) return fail(ENOENT);
  const int fd = next_fd_++;
  fds_.insert(fd);
  return fd;
}

int FakeV4l2Device::close(int fd) {
  std::lock_guard lock(mutex_);
  if (!fds_.erase(fd)) return fail(EBADF);
  if (fd == owner_) {  // closing the owner frees the queue, like the kernel
    owner_ = -1;
    streaming_ = false;
    bufs_.clear();
    done_order_.clear();
  }
  return 0;
}

void FakeV4l2Device::unplug() {
  std::lock_guard lock(mutex_);
  present_ = false;
}

void FakeV4l2Device::replug() {
  std::lock_guard lock(mutex_);
  present_ = true;
  sequence_ = 0;
}

std::uint64_t FakeV4l2Device::frames_produced() const {
  std::lock_guard lock(mutex_);
  return produced_;
}
std::uint64_t FakeV4l2Device::lost_no_buffer() const {
  std::lock_guard lock(mutex_);
  return no_buffer_;
}
int FakeV4l2Device::open_handles() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(fds_.size());
}
int FakeV4l2Device::mapped_buffers() const {
  std::lock_guard lock(mutex_);
  return mapped_;
}

int FakeV4l2Device::ioctl(int fd, unsigned long request, void* arg) {
  std::lock_guard lock(mutex_);
  if (!fds_.count(fd)) return fail(EBADF);
  if (!present_) return fail(ENODEV);
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* c = static_cast<v4l2_capability*>(arg);
      std::memset(c, 0, sizeof *c);
      std::strncpy(reinterpret_cast<char*>(c->driver), "toonstage-fake", sizeof c->driver - 1);
      std::strncpy(reinterpret_cast<char*>(c->card), options_.card.c_str(), sizeof c->card - 1);
      std::strncpy(reinterpret_cast<char*>(c->bus_info), "platform:toonstage-sim",
                   sizeof c->bus_info - 1);
      c->version = (6u << 16) | (1u << 8);
      c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* d = static_cast<v4l2_fmtdesc*>(arg);
      if (d->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || d->index >= options_.formats.size())
        return fail(EINVAL);
      d->pixelformat = options_.formats[d->index];
      d->flags = d->pixelformat == V4L2_PIX_FMT_MJPEG ? V4L2_FMT_FLAG_COMPRESSED : 0;
      return 0;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT:
    case VIDIOC_TRY_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (request != VIDIOC_G_FMT) {
        if (request == VIDIOC_S_FMT && !bufs_.empty()) return fail(EBUSY);
        auto& p = f->fmt.pix;
        // Like real drivers: adjust, do not refuse.
        std::uint32_t fcc = p.pixelformat;
        if (std::find(options_.formats.begin(), options_.formats.end(), fcc) ==
            options_.formats.end())
          fcc = options_.formats.front();
        const std::uint32_t w = std::clamp<std::uint32_t>(
            p.width & ~1u, 16, static_cast<std::uint32_t>(options_.max_width));
        const std::uint32_t h = std::clamp<std::uint32_t>(
            p.height, 16, static_cast<std::uint32_t>(options_.max_height));
        if (request == VIDIOC_S_FMT) {
          fourcc_ = fcc;
          width_ = w;
          height_ = h;
        } else {
          p.pixelformat = fcc;
          p.width = w;
          p.height = h;
          return 0;
        }
      }
      auto& p = f->fmt.pix;
      p.width = width_;
      p.height = height_;
      p.pixelformat = fourcc_;
      p.field = V4L2_FIELD_NONE;
      bytesperline_ = fourcc_ == V4L2_PIX_FMT_YUYV   ? width_ * 2
                      : fourcc_ == V4L2_PIX_FMT_GREY ? width_
                                                     : 0;
      sizeimage_ = fourcc_ == V4L2_PIX_FMT_MJPEG ? width_ * height_ * 2 : bytesperline_ * height_;
      p.bytesperline = bytesperline_;
      p.sizeimage = sizeimage_;
      p.colorspace = V4L2_COLORSPACE_SRGB;
      return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto* p = static_cast<v4l2_streamparm*>(arg);
      if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      auto& tpf = p->parm.capture.timeperframe;
      if (request == VIDIOC_S_PARM && tpf.numerator > 0 && tpf.denominator > 0)
        fps_ = std::clamp(static_cast<double>(tpf.denominator) / tpf.numerator, 1.0, 240.0);
      p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      tpf.numerator = 1000;
      tpf.denominator = static_cast<std::uint32_t>(std::lround(fps_ * 1000));
      return 0;
    }
    case VIDIOC_REQBUFS: {
      auto* r = static_cast<v4l2_requestbuffers*>(arg);
      if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP)
        return fail(EINVAL);
      if (owner_ >= 0 && owner_ != fd) return fail(EBUSY);
      if (streaming_) return fail(EBUSY);
      if (r->count > 0 && mapped_ > 0) return fail(EBUSY);
      bufs_.clear();
      done_order_.clear();
      r->count = std::min<std::uint32_t>(r->count, 16);
      if (r->count == 0) {
        owner_ = -1;
        return 0;
      }
      // Sizes come from the current format (the MJPEG worst case for compressed formats).
      if (sizeimage_ == 0) {
        bytesperline_ = fourcc_ == V4L2_PIX_FMT_YUYV   ? width_ * 2
                        : fourcc_ == V4L2_PIX_FMT_GREY ? width_
                                                       : 0;
        sizeimage_ = fourcc_ == V4L2_PIX_FMT_MJPEG ? width_ * height_ * 2 : bytesperline_ * height_;
      }
      bufs_.resize(r->count);
      for (auto& b : bufs_) b.data.assign(sizeimage_, 0);
      owner_ = fd;
      return 0;
    }
    case VIDIOC_QUERYBUF:
    case VIDIOC_QBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (fd != owner_ || b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP ||
          b->index >= bufs_.size())
        return fail(EINVAL);
      auto& buf = bufs_[b->index];
      if (request == VIDIOC_QUERYBUF) {
        b->length = static_cast<std::uint32_t>(buf.data.size());
        b->m.offset = static_cast<std::uint32_t>(b->index * kBufferStride);
        b->flags = (buf.queued ? V4L2_BUF_FLAG_QUEUED : 0) | (buf.done ? V4L2_BUF_FLAG_DONE : 0);
        return 0;
      }
      if (buf.queued || buf.done) return fail(EINVAL);
      buf.queued = true;
      return 0;
    }
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (fd != owner_ || !streaming_) return fail(EINVAL);
      produce_locked(stage::monotonic_now_ns());
      if (!present_) return fail(ENODEV);
      if (done_order_.empty()) return fail(EAGAIN);
      const std::size_t i = done_order_.front();
      done_order_.erase(done_order_.begin());
      auto& buf = bufs_[i];
      buf.done = false;
      b->index = static_cast<std::uint32_t>(i);
      b->bytesused = buf.bytesused;
      b->length = static_cast<std::uint32_t>(buf.data.size());
      b->sequence = buf.sequence;
      b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE | buf.flags;
      b->field = V4L2_FIELD_NONE;
      b->timestamp.tv_sec = buf.timestamp / 1'000'000'000;
      b->timestamp.tv_usec = (buf.timestamp % 1'000'000'000) / 1000;
      return 0;
    }
    case VIDIOC_STREAMON: {
      if (fd != owner_ || *static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE)
        return fail(EINVAL);
      if (!streaming_) {
        streaming_ = true;
        stream_start_ = stage::monotonic_now_ns();
        k_ = 0;
        drivers::CameraSettings s;
        s.width = static_cast<int>(width_);
        s.height = static_cast<int>(height_);
        s.fps = fps_;
        source_ = options_.source ? options_.source(s) : nullptr;
      }
      return 0;
    }
    case VIDIOC_STREAMOFF: {
      if (fd != owner_ || *static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE)
        return fail(EINVAL);
      streaming_ = false;
      for (auto& b : bufs_) b.queued = b.done = false;  // all buffers back to the application
      done_order_.clear();
      return 0;
    }
    default: return fail(ENOTTY);
  }
}

bool FakeV4l2Device::produce_locked(stage::Nanos now) {
  if (!streaming_ || !present_) return false;
  const stage::Nanos due =
      stream_start_ + static_cast<stage::Nanos>(std::llround(static_cast<double>(k_) * 1e9 / fps_));
  if (now < due) return false;
  // A due frame: into the first queued buffer, or lost when the application queued none.
  ++k_;
  while (options_.skip_sequence.count(sequence_)) ++sequence_;  // the driver dropped these
  const std::uint32_t seq = sequence_++;
  ++produced_;
  if (options_.unplug_after && produced_ >= options_.unplug_after) {
    present_ = false;
    options_.unplug_after = 0;
    return false;
  }
  auto it = std::find_if(bufs_.begin(), bufs_.end(), [](const Buf& b) { return b.queued; });
  if (it == bufs_.end()) {
    ++no_buffer_;  // like the kernel: no buffer queued, the frame (and its sequence) is lost
    return false;
  }
  Buf& b = *it;
  cv::Mat bgr;
  if (source_) source_->render(static_cast<double>(due - stream_start_) * 1e-9, seq, bgr);
  if (bgr.empty())
    bgr = cv::Mat(static_cast<int>(height_), static_cast<int>(width_), CV_8UC3,
                  cv::Scalar(40, 80, 120));
  if (fourcc_ == V4L2_PIX_FMT_YUYV) {
    bgr_to_yuyv(bgr, b.data.data(), bytesperline_);
    b.bytesused = bytesperline_ * height_;
  } else if (fourcc_ == V4L2_PIX_FMT_GREY) {
    cv::Mat g(static_cast<int>(height_), static_cast<int>(width_), CV_8UC1, b.data.data(),
              bytesperline_);
    cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
    b.bytesused = bytesperline_ * height_;
  } else {
    std::vector<std::uint8_t> jpg;
    cv::imencode(".jpg", bgr, jpg, {cv::IMWRITE_JPEG_QUALITY, 90});
    const std::size_t n = std::min(jpg.size(), b.data.size());
    std::memcpy(b.data.data(), jpg.data(), n);
    b.bytesused = static_cast<std::uint32_t>(n);
  }
  b.sequence = seq;
  b.timestamp = due;  // start-of-exposure in CLOCK_MONOTONIC
  b.flags = options_.error_sequence.count(seq) ? V4L2_BUF_FLAG_ERROR : 0;
  b.queued = false;
  b.done = true;
  done_order_.push_back(static_cast<std::size_t>(it - bufs_.begin()));
  return true;
}

void* FakeV4l2Device::mmap(std::size_t length, int fd, off_t offset) {
  std::lock_guard lock(mutex_);
  if (!present_) {
    errno = ENODEV;
    return MAP_FAILED;
  }
  const std::size_t i = static_cast<std::size_t>(offset) / kBufferStride;
  if (fd != owner_ || static_cast<std::size_t>(offset) % kBufferStride || i >= bufs_.size() ||
      length > bufs_[i].data.size()) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  ++mapped_;
  return bufs_[i].data.data();
}

int FakeV4l2Device::munmap(void*, std::size_t) {
  std::lock_guard lock(mutex_);
  if (mapped_ > 0) --mapped_;
  return 0;
}

int FakeV4l2Device::poll(pollfd* fds, nfds_t n, int timeout_ms) {
  const auto end =
      std::chrono::steady_clock::now() + std::chrono::milliseconds(std::max(0, timeout_ms));
  for (;;) {
    int ready = 0;
    {
      std::lock_guard lock(mutex_);
      for (nfds_t i = 0; i < n; ++i) {
        fds[i].revents = 0;
        if (!fds_.count(fds[i].fd)) {
          fds[i].revents = POLLNVAL;
        } else if (!present_) {
          fds[i].revents = POLLERR;
        } else {
          produce_locked(stage::monotonic_now_ns());
          if (!present_)
            fds[i].revents = POLLERR;
          else if (fds[i].fd == owner_ && !done_order_.empty())
            fds[i].revents = static_cast<short>(fds[i].events & POLLIN);
        }
        if (fds[i].revents) ++ready;
      }
    }
    if (ready || std::chrono::steady_clock::now() >= end) return ready;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

}  // namespace toonstage::sim
