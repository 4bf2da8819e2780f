#include "sim/usb/emulated_usb_bus.hpp"

#include <libusb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <thread>

namespace toonstage::sim {

EmulatedUsbBus::EmulatedUsbBus(std::vector<EmulatedUsbDevice> devices)
    : devices_(std::move(devices)) {}

EmulatedUsbBus::~EmulatedUsbBus() {
  close();
}

int EmulatedUsbBus::list(std::vector<drivers::hub::UsbDeviceEntry>* out) {
  for (std::size_t i = 0; i < devices_.size(); ++i) {
    const auto& d = devices_[i];
    if (d.hub && !d.hub->present()) continue;  // unplugged devices vanish from the bus
    drivers::hub::UsbDeviceEntry e;
    e.vid = d.vid;
    e.pid = d.pid;
    e.bus = 1;
    e.address = static_cast<int>(i) + 2;
    e.index = i;
    e.serial = d.hub ? d.hub->serial() : "";
    e.product = d.hub ? "marker hub (emulated)" : "some other device";
    out->push_back(e);
  }
  return 0;
}

int EmulatedUsbBus::open(const drivers::hub::UsbDeviceEntry& device) {
  close();
  if (device.index >= devices_.size() || !devices_[device.index].hub) return LIBUSB_ERROR_ACCESS;
  int fd = -1;
  if (!devices_[device.index].hub->connect(&fd)) return LIBUSB_ERROR_NO_DEVICE;
  fd_ = fd;
  open_index_ = device.index;
  return 0;
}

int EmulatedUsbBus::claim(int interface) {
  if (fd_ < 0) return LIBUSB_ERROR_NO_DEVICE;
  if (interface != 0) return LIBUSB_ERROR_NOT_FOUND;
  ++claims_;
  return 0;
}

int EmulatedUsbBus::submit_in(int slot, std::uint8_t endpoint, int length) {
  if (fd_ < 0) return LIBUSB_ERROR_NO_DEVICE;
  if (endpoint != 0x81 || length <= 0) return LIBUSB_ERROR_INVALID_PARAM;
  pending_.emplace_back(slot, length);
  return 0;
}

int EmulatedUsbBus::handle_events(int timeout_ms, const Completion& done) {
  if (fd_ < 0 || pending_.empty()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
    return 0;
  }
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, timeout_ms);
  if (r <= 0) return 0;
  auto [slot, length] = pending_.front();
  pending_.erase(pending_.begin());
  std::vector<std::uint8_t> buf(static_cast<std::size_t>(length));
  const ssize_t n = ::recv(fd_, buf.data(), buf.size(), 0);
  if (n <= 0) {
    // The device went away: every transfer in flight completes with NO_DEVICE.
    auto all = pending_;
    pending_.clear();
    done(slot, LIBUSB_TRANSFER_NO_DEVICE, nullptr, 0);
    for (auto [s, l] : all) done(s, LIBUSB_TRANSFER_NO_DEVICE, nullptr, 0);
    return 0;
  }
  done(slot, LIBUSB_TRANSFER_COMPLETED, buf.data(), static_cast<int>(n));
  return 0;
}

int EmulatedUsbBus::bulk_out(std::uint8_t endpoint, const std::uint8_t* data, int length,
                             int* transferred, int) {
  *transferred = 0;
  if (fd_ < 0) return LIBUSB_ERROR_NO_DEVICE;
  if (endpoint != 0x01) return LIBUSB_ERROR_INVALID_PARAM;
  const ssize_t n = ::send(fd_, data, static_cast<std::size_t>(length), MSG_NOSIGNAL);
  if (n < 0) return errno == EAGAIN ? LIBUSB_ERROR_TIMEOUT : LIBUSB_ERROR_NO_DEVICE;
  *transferred = static_cast<int>(n);
  return 0;
}

void EmulatedUsbBus::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  pending_.clear();
}

bool EmulatedUsbBus::take_arrival() {
  bool any_absent = false;
  for (const auto& d : devices_)
    if (d.hub && !d.hub->present()) any_absent = true;
  const bool arrived = was_absent_ && !any_absent;
  was_absent_ = any_absent;
  return arrived;
}

std::string EmulatedUsbBus::error_name(int code) {
  return libusb_error_name(code);
}

}  // namespace toonstage::sim
