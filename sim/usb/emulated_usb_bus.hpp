#pragma once
// A USB bus with hub emulators plugged into it, behind the UsbApi seam of the libusb transport
// (this machine has no USB host controller; dummy_hcd cannot be loaded). Bulk-IN transfers
// complete with the emulator's bytes, bulk-OUT carries commands to it, an emulator unplug fault
// completes the transfers in flight with LIBUSB_TRANSFER_NO_DEVICE, and its return raises a
// hotplug arrival, as libusb would.
#include <memory>
#include <mutex>
#include <vector>

#include "drivers/markers/hub/usb_transport.hpp"
#include "sim/hub/hub_emulator.hpp"

namespace toonstage::sim {

struct EmulatedUsbDevice {
  std::uint16_t vid = drivers::hub::kDefaultHubVid, pid = drivers::hub::kDefaultHubPid;
  std::shared_ptr<HubEmulator> hub;  // nullptr: some other device on the bus
};

class EmulatedUsbBus final : public drivers::hub::UsbApi {
 public:
  explicit EmulatedUsbBus(std::vector<EmulatedUsbDevice> devices);
  ~EmulatedUsbBus() override;
  int list(std::vector<drivers::hub::UsbDeviceEntry>* out) override;
  int open(const drivers::hub::UsbDeviceEntry& device) override;
  int claim(int interface) override;
  int submit_in(int slot, std::uint8_t endpoint, int length) override;
  int handle_events(int timeout_ms, const Completion& done) override;
  int bulk_out(std::uint8_t endpoint, const std::uint8_t* data, int length, int* transferred,
               int timeout_ms) override;
  void close() override;
  bool hotplug_supported() override { return true; }
  bool take_arrival() override;
  std::string error_name(int code) override;
  int claims() const { return claims_; }

 private:
  std::vector<EmulatedUsbDevice> devices_;
  int fd_ = -1;
  std::size_t open_index_ = 0;
  std::vector<std::pair<int, int>> pending_;  // (slot, length) in submission order
  bool was_absent_ = false;
  int claims_ = 0;
};

}  // namespace toonstage::sim
