#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "drivers/markers/hub/hub_transport.hpp"

namespace toonstage::drivers::hub {

FdTransport::FdTransport(Opener opener, std::string description)
    : opener_(std::move(opener)), description_(std::move(description)) {}

FdTransport::~FdTransport() {
  disconnect();
}

Status FdTransport::connect() {
  disconnect();
  int fd = -1;
  Status s = opener_(&fd);
  if (!s) return s;
  fd_ = fd;
  return Status::ok();
}

Status FdTransport::read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout,
                         std::size_t* n) {
  *n = 0;
  if (fd_ < 0) return {Status::Code::kDisconnected, description_ + ": not connected"};
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, static_cast<int>(timeout.count()));
  if (r < 0) {
    if (errno == EINTR) return Status::ok();
    return {Status::Code::kIo, description_ + ": poll: " + std::strerror(errno)};
  }
  if (r == 0) return Status::ok();
  const ssize_t got = ::read(fd_, buffer.data(), buffer.size());
  if (got > 0) {
    *n = static_cast<std::size_t>(got);
    return Status::ok();
  }
  if (got == 0) return {Status::Code::kDisconnected, description_ + ": end of stream"};
  if (errno == EAGAIN || errno == EINTR) return Status::ok();
  if (errno == ENODEV || errno == EIO || errno == ECONNRESET)
    return {Status::Code::kDisconnected, description_ + ": " + std::strerror(errno)};
  return {Status::Code::kIo, description_ + ": read: " + std::strerror(errno)};
}

Status FdTransport::write(std::span<const std::uint8_t> bytes) {
  if (fd_ < 0) return {Status::Code::kDisconnected, description_ + ": not connected"};
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t w = ::send(fd_, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
    if (w >= 0) {
      done += static_cast<std::size_t>(w);
      continue;
    }
    if (errno == ENOTSOCK) {  // a tty or pipe: plain write (SIGPIPE does not apply to ttys)
      const ssize_t w2 = ::write(fd_, bytes.data() + done, bytes.size() - done);
      if (w2 >= 0) {
        done += static_cast<std::size_t>(w2);
        continue;
      }
    }
    if (errno == EINTR) continue;
    if (errno == EAGAIN) {
      pollfd p{fd_, POLLOUT, 0};
      if (::poll(&p, 1, 500) <= 0)
        return {Status::Code::kTimeout, description_ + ": write timed out"};
      continue;
    }
    if (errno == EPIPE || errno == ECONNRESET || errno == ENODEV || errno == EIO)
      return {Status::Code::kDisconnected, description_ + ": " + std::strerror(errno)};
    return {Status::Code::kIo, description_ + ": write: " + std::strerror(errno)};
  }
  return Status::ok();
}

void FdTransport::disconnect() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

FdTransport::Opener serial_opener(std::string path) {
  return [path](int* out) -> Status {
    const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) {
      const auto code = errno == ENOENT   ? Status::Code::kNotFound
                        : errno == EACCES ? Status::Code::kPermission
                                          : Status::Code::kIo;
      return {code, path + ": " + std::strerror(errno)};
    }
    termios tio{};
    if (::tcgetattr(fd, &tio) == 0) {  // a tty: raw bytes, no echo or line discipline
      ::cfmakeraw(&tio);
      ::tcsetattr(fd, TCSANOW, &tio);
    }
    *out = fd;
    return Status::ok();
  };
}

}  // namespace toonstage::drivers::hub
