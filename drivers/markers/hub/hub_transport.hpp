#pragma once
// A byte pipe to a marker hub. The hub protocol runs over any of them: libusb bulk endpoints
// (usb_transport.hpp), a file descriptor (a CDC-ACM tty, a pty, or the socketpair of the
// emulator in sim/: fd_transport.hpp).
#include <chrono>
#include <cstdint>
#include <functional>
#include <span>
#include <string>

#include "core/common/error.hpp"

namespace toonstage::drivers::hub {

class HubTransport {
 public:
  virtual ~HubTransport() = default;
  // Opens (or re-opens) the link. kNotFound when the device is absent.
  virtual Status connect() = 0;
  // Reads what is available, waiting at most `timeout`. *n = 0 on timeout. kDisconnected when
  // the device went away (EOF, ENODEV, LIBUSB_ERROR_NO_DEVICE).
  virtual Status read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout,
                      std::size_t* n) = 0;
  // Writes all of `bytes` or fails.
  virtual Status write(std::span<const std::uint8_t> bytes) = 0;
  virtual void disconnect() = 0;
  // For logs: "usb 1209:7357 serial X", "fd socketpair"...
  virtual std::string describe() const = 0;
  // True when the transport learnt (hotplug) that its device may be back: ends a reconnect
  // backoff early. Transports without hotplug keep the default.
  virtual bool arrival_pending() { return false; }
};

// A transport over a file descriptor obtained from `opener` at each connect(); the transport
// owns and closes it.
class FdTransport final : public HubTransport {
 public:
  using Opener = std::function<Status(int* fd)>;
  FdTransport(Opener opener, std::string description);
  ~FdTransport() override;
  Status connect() override;
  Status read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout,
              std::size_t* n) override;
  Status write(std::span<const std::uint8_t> bytes) override;
  void disconnect() override;
  std::string describe() const override { return description_; }

 private:
  Opener opener_;
  std::string description_;
  int fd_ = -1;
};

// Opener for a serial device path (a hub enumerating as CDC-ACM): raw mode, non-blocking.
FdTransport::Opener serial_opener(std::string path);

}  // namespace toonstage::drivers::hub
