#pragma once
// The marker hub on USB (libusb-1.0): find it by VID:PID (and serial), claim its interface, keep
// several asynchronous bulk-IN transfers in flight, write commands with bulk-OUT, report an
// unplug (LIBUSB_ERROR_NO_DEVICE / LIBUSB_TRANSFER_NO_DEVICE) as kDisconnected so the hub
// session reconnects, and use hotplug arrival events where libusb supports them.
// All libusb calls go through UsbApi; this machine has no USB host controller, so tests run the
// transport against sim/usb's emulated bus with the hub emulator behind it.
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "drivers/markers/hub/hub_transport.hpp"

namespace toonstage::drivers::hub {

// pid.codes test VID/PID until the hub has its own allocation.
inline constexpr std::uint16_t kDefaultHubVid = 0x1209;
inline constexpr std::uint16_t kDefaultHubPid = 0x7357;

struct UsbDeviceEntry {
  std::uint16_t vid = 0, pid = 0;
  int bus = 0, address = 0;
  std::string serial, manufacturer, product;  // empty when unreadable (permissions)
  std::size_t index = 0;                      // position in the backend's list
};

// The libusb calls the transport makes. Codes are libusb's (0 / LIBUSB_ERROR_*; transfer
// statuses LIBUSB_TRANSFER_*).
class UsbApi {
 public:
  using Completion =
      std::function<void(int slot, int status, const std::uint8_t* data, int length)>;
  virtual ~UsbApi() = default;
  virtual int list(std::vector<UsbDeviceEntry>* out) = 0;
  virtual int open(const UsbDeviceEntry& device) = 0;  // one open device at a time
  virtual int claim(int interface) = 0;                // detaches a kernel driver if needed
  virtual int submit_in(int slot, std::uint8_t endpoint, int length) = 0;
  virtual int handle_events(int timeout_ms, const Completion& done) = 0;
  virtual int bulk_out(std::uint8_t endpoint, const std::uint8_t* data, int length,
                       int* transferred, int timeout_ms) = 0;
  virtual void close() = 0;  // cancels transfers, releases the interface, closes
  virtual bool hotplug_supported() = 0;
  virtual bool take_arrival() = 0;  // a matching device arrived since the last call
  virtual std::string error_name(int code) = 0;
};

// libusb-1.0 behind UsbApi (nullptr when built without libusb). `vid`/`pid` filter hotplug.
std::unique_ptr<UsbApi> make_libusb_api(std::uint16_t vid, std::uint16_t pid);

struct UsbHubOptions {
  std::uint16_t vid = kDefaultHubVid, pid = kDefaultHubPid;
  std::string serial;  // "" = the first matching hub
  int interface = 0;
  std::uint8_t endpoint_in = 0x81, endpoint_out = 0x01;
  int transfers = 4;         // bulk-IN transfers kept in flight
  int transfer_size = 4096;  // bytes each
};

// "VID:PID" (hex) or a serial number, as in the config's markers.device.
bool parse_usb_device_spec(const std::string& spec, UsbHubOptions* options);

class UsbTransport final : public HubTransport {
 public:
  UsbTransport(UsbHubOptions options, std::unique_ptr<UsbApi> api);
  ~UsbTransport() override;
  Status connect() override;
  Status read(std::span<std::uint8_t> buffer, std::chrono::milliseconds timeout,
              std::size_t* n) override;
  Status write(std::span<const std::uint8_t> bytes) override;
  void disconnect() override;
  std::string describe() const override;
  bool arrival_pending() override;

 private:
  UsbHubOptions options_;
  std::unique_ptr<UsbApi> api_;
  bool open_ = false;
  bool lost_ = false;
  std::string lost_why_;
  std::deque<std::uint8_t> rx_;  // completed bytes not yet read (bounded by the transfers)
  std::string opened_serial_;
};

}  // namespace toonstage::drivers::hub
