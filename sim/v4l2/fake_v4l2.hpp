#pragma once
// A user-space V4L2 capture device behind the V4l2Syscalls seam: this machine has no
// /dev/video and cannot load vivid or v4l2loopback, so the V4L2 backend is tested against this
// emulation of the kernel's side of the ioctls it makes (QUERYCAP, ENUM_FMT, S_FMT, S_PARM,
// REQBUFS, QUERYBUF, mmap, QBUF, DQBUF, STREAMON/OFF, poll), with the kernel's structures and
// errno conventions. It is not a kernel driver: behaviour outside this set answers ENOTTY.
// Frames come from a sim FrameSource, encoded as YUYV, MJPEG or GREY, stamped with
// CLOCK_MONOTONIC and a sequence number; faults: skipped sequence numbers (driver drops),
// frames flagged V4L2_BUF_FLAG_ERROR, and unplug (every call then fails with ENODEV).
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "drivers/cameras/v4l2/v4l2_syscalls.hpp"
#include "sim/cameras/sim_camera.hpp"

namespace toonstage::sim {

struct FakeV4l2Options {
  std::string path = "/dev/video0";
  std::string card = "toonstage fake V4L2 camera";
  std::vector<std::uint32_t> formats;  // fourccs offered; empty = YUYV, MJPG, GREY
  int max_width = 1920, max_height = 1080;
  double fps = 30.0;  // default rate (S_PARM may change it)
  FrameSourceFactory source = test_pattern_source();
  std::set<std::uint32_t> skip_sequence;   // sequence numbers the "driver" drops
  std::set<std::uint32_t> error_sequence;  // delivered with V4L2_BUF_FLAG_ERROR
  std::uint64_t unplug_after = 0;          // frames produced before ENODEV (0: never)
};

class FakeV4l2Device final : public drivers::V4l2Syscalls {
 public:
  explicit FakeV4l2Device(FakeV4l2Options options);
  ~FakeV4l2Device() override;

  int open(const char* path, int flags) override;
  int close(int fd) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  void* mmap(std::size_t length, int fd, off_t offset) override;
  int munmap(void* addr, std::size_t length) override;
  int poll(pollfd* fds, nfds_t n, int timeout_ms) override;

  void unplug();
  void replug();  // a fresh device: sequence restarts at 0
  std::uint64_t frames_produced() const;
  // Frames that were due while the application had no buffer queued (lost, as in the kernel).
  std::uint64_t lost_no_buffer() const;
  int open_handles() const;
  int mapped_buffers() const;

 private:
  struct Buf {
    std::vector<std::uint8_t> data;
    bool queued = false, done = false;
    std::uint32_t bytesused = 0, sequence = 0, flags = 0;
    stage::Nanos timestamp = 0;
  };
  bool produce_locked(stage::Nanos now);  // fills one queued buffer if a frame is due
  int fail(int e) const;

  FakeV4l2Options options_;
  mutable std::mutex mutex_;
  bool present_ = true;
  int next_fd_ = 1000;
  std::set<int> fds_;
  int owner_ = -1;  // fd that holds the buffers / streams
  std::uint32_t width_ = 640, height_ = 480, fourcc_ = 0, bytesperline_ = 0, sizeimage_ = 0;
  double fps_;
  std::vector<Buf> bufs_;
  std::vector<std::size_t> done_order_;
  bool streaming_ = false;
  stage::Nanos stream_start_ = 0;
  std::uint64_t k_ = 0;  // frames due so far in this stream
  std::uint32_t sequence_ = 0;
  std::uint64_t produced_ = 0;
  std::uint64_t no_buffer_ = 0;
  int mapped_ = 0;
  std::unique_ptr<FrameSource> source_;
};

}  // namespace toonstage::sim
