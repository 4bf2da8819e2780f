#include "drivers/markers/hub/usb_transport.hpp"

#include <libusb.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "core/common/log.hpp"

namespace toonstage::drivers::hub {
namespace {

auto logger() {
  return log::get("usb");
}

std::string hex4(std::uint16_t v) {
  char b[8];
  std::snprintf(b, sizeof b, "%04x", v);
  return b;
}

}  // namespace

bool parse_usb_device_spec(const std::string& spec, UsbHubOptions* o) {
  if (spec.empty()) return true;
  const auto colon = spec.find(':');
  if (colon == 4 && spec.size() == 9) {
    char* end = nullptr;
    const unsigned long vid = std::strtoul(spec.substr(0, 4).c_str(), &end, 16);
    if (*end) return false;
    const unsigned long pid = std::strtoul(spec.substr(5).c_str(), &end, 16);
    if (*end) return false;
    o->vid = static_cast<std::uint16_t>(vid);
    o->pid = static_cast<std::uint16_t>(pid);
    return true;
  }
  if (colon != std::string::npos) return false;
  o->serial = spec;
  return true;
}

UsbTransport::UsbTransport(UsbHubOptions options, std::unique_ptr<UsbApi> api)
    : options_(std::move(options)), api_(std::move(api)) {}

UsbTransport::~UsbTransport() {
  disconnect();
}

std::string UsbTransport::describe() const {
  std::string s = "usb " + hex4(options_.vid) + ":" + hex4(options_.pid);
  const std::string& serial = opened_serial_.empty() ? options_.serial : opened_serial_;
  if (!serial.empty()) s += " serial " + serial;
  return s;
}

Status UsbTransport::connect() {
  disconnect();
  if (!api_) return {Status::Code::kUnsupported, describe() + ": built without libusb"};
  std::vector<UsbDeviceEntry> devices;
  if (int r = api_->list(&devices); r < 0)
    return {Status::Code::kIo, describe() + ": cannot list USB devices: " + api_->error_name(r)};
  const UsbDeviceEntry* match = nullptr;
  std::size_t same_ids = 0;
  for (const auto& d : devices) {
    if (d.vid != options_.vid || d.pid != options_.pid) continue;
    ++same_ids;
    if (!options_.serial.empty() && d.serial != options_.serial) continue;
    match = &d;
    break;
  }
  if (!match) {
    std::string m = describe() + ": no marker hub on the USB bus (" +
                    std::to_string(devices.size()) + " USB devices seen";
    if (same_ids) m += ", " + std::to_string(same_ids) + " hub(s) with another serial";
    return {Status::Code::kNotFound, m + ")"};
  }
  if (int r = api_->open(*match); r < 0) {
    const auto code = r == LIBUSB_ERROR_ACCESS      ? Status::Code::kPermission
                      : r == LIBUSB_ERROR_NO_DEVICE ? Status::Code::kNotFound
                                                    : Status::Code::kIo;
    std::string m = describe() + ": open: " + api_->error_name(r);
    if (r == LIBUSB_ERROR_ACCESS)
      m += " (install systemd/udev rules so the daemon's user may open it)";
    return {code, m};
  }
  if (int r = api_->claim(options_.interface); r < 0) {
    api_->close();
    return {r == LIBUSB_ERROR_BUSY ? Status::Code::kBusy : Status::Code::kIo,
            describe() + ": claim interface " + std::to_string(options_.interface) + ": " +
                api_->error_name(r)};
  }
  opened_serial_ = match->serial;
  for (int i = 0; i < std::max(1, options_.transfers); ++i) {
    if (int r = api_->submit_in(i, options_.endpoint_in, options_.transfer_size); r < 0) {
      api_->close();
      return {Status::Code::kIo, describe() + ": submit transfer: " + api_->error_name(r)};
    }
  }
  open_ = true;
  lost_ = false;
  rx_.clear();
  return Status::ok();
}

Status UsbTransport::read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout,
                          std::size_t* n) {
  *n = 0;
  if (!open_) return {Status::Code::kDisconnected, describe() + ": not connected"};
  if (rx_.empty() && !lost_) {
    const int r = api_->handle_events(
        static_cast<int>(timeout.count()),
        [this](int slot, int status, const std::uint8_t* data, int len) {
          if (status == LIBUSB_TRANSFER_COMPLETED) {
            rx_.insert(rx_.end(), data, data + std::max(0, len));
          } else if (status == LIBUSB_TRANSFER_NO_DEVICE) {
            lost_ = true;
            lost_why_ = "device unplugged";
            return;
          } else if (status != LIBUSB_TRANSFER_TIMED_OUT && status != LIBUSB_TRANSFER_CANCELLED) {
            logger()->warn("{}: bulk-in transfer status {}", describe(), status);
          }
          if (status == LIBUSB_TRANSFER_CANCELLED) return;
          // Keep the transfer in flight.
          if (int s = api_->submit_in(slot, options_.endpoint_in, options_.transfer_size); s < 0) {
            lost_ = true;
            lost_why_ = "resubmit: " + api_->error_name(s);
          }
        });
    if (r == LIBUSB_ERROR_NO_DEVICE) {
      lost_ = true;
      lost_why_ = "device unplugged";
    } else if (r < 0 && r != LIBUSB_ERROR_INTERRUPTED && r != LIBUSB_ERROR_TIMEOUT) {
      return {Status::Code::kIo, describe() + ": events: " + api_->error_name(r)};
    }
  }
  const std::size_t k = std::min(buffer.size(), rx_.size());
  std::copy_n(rx_.begin(), k, buffer.begin());
  rx_.erase(rx_.begin(), rx_.begin() + static_cast<std::ptrdiff_t>(k));
  *n = k;
  if (k == 0 && lost_) return {Status::Code::kDisconnected, describe() + ": " + lost_why_};
  return Status::ok();
}

Status UsbTransport::write(std::span<const std::uint8_t> bytes) {
  if (!open_ || lost_) return {Status::Code::kDisconnected, describe() + ": not connected"};
  std::size_t done = 0;
  while (done < bytes.size()) {
    int sent = 0;
    const int r = api_->bulk_out(options_.endpoint_out, bytes.data() + done,
                                 static_cast<int>(bytes.size() - done), &sent, 500);
    if (r == LIBUSB_ERROR_NO_DEVICE) {
      lost_ = true;
      lost_why_ = "device unplugged";
      return {Status::Code::kDisconnected, describe() + ": device unplugged"};
    }
    if (r < 0 && !(r == LIBUSB_ERROR_TIMEOUT && sent > 0))
      return {r == LIBUSB_ERROR_TIMEOUT ? Status::Code::kTimeout : Status::Code::kIo,
              describe() + ": bulk-out: " + api_->error_name(r)};
    done += static_cast<std::size_t>(sent);
  }
  return Status::ok();
}

void UsbTransport::disconnect() {
  if (open_ && api_) api_->close();
  open_ = false;
  rx_.clear();
}

bool UsbTransport::arrival_pending() {
  return api_ && api_->hotplug_supported() && api_->take_arrival();
}

}  // namespace toonstage::drivers::hub
