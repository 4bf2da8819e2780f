#pragma once
// The narrow seam between the V4L2 backend and the kernel: the five calls it makes. The real
// implementation forwards to libc; tests (this machine has no /dev/video and cannot load vivid
// or v4l2loopback) use sim/v4l2's user-space device emulation, which answers the same ioctls
// with the same structures. Every call follows the libc convention: -1 (MAP_FAILED for mmap)
// and errno on failure.
#include <poll.h>
#include <sys/types.h>

#include <cstddef>
#include <memory>

namespace toonstage::drivers {

class V4l2Syscalls {
 public:
  virtual ~V4l2Syscalls() = default;
  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(std::size_t length, int fd, off_t offset) = 0;  // PROT_READ|WRITE, SHARED
  virtual int munmap(void* addr, std::size_t length) = 0;
  virtual int poll(pollfd* fds, nfds_t n, int timeout_ms) = 0;
};

// libc's open/close/ioctl/mmap/munmap/poll (ioctl retried on EINTR).
std::shared_ptr<V4l2Syscalls> system_v4l2_syscalls();

}  // namespace toonstage::drivers
