// libusb-1.0 behind UsbApi: one context per transport, asynchronous bulk-IN transfers, hotplug
// arrival callbacks where the platform supports them.
#include <libusb.h>

#include <array>
#include <atomic>
#include <vector>

#include "drivers/markers/hub/usb_transport.hpp"

namespace toonstage::drivers::hub {
namespace {

class LibusbApi final : public UsbApi {
 public:
  LibusbApi(std::uint16_t vid, std::uint16_t pid) {
    if (libusb_init(&ctx_) != 0) ctx_ = nullptr;
    if (ctx_ && libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG)) {
      hotplug_ = libusb_hotplug_register_callback(ctx_, LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED,
                                                  LIBUSB_HOTPLUG_NO_FLAGS, vid, pid,
                                                  LIBUSB_HOTPLUG_MATCH_ANY, &LibusbApi::on_hotplug,
                                                  this, &hotplug_handle_) == LIBUSB_SUCCESS;
    }
  }
  ~LibusbApi() override {
    close();
    if (ctx_ && hotplug_) libusb_hotplug_deregister_callback(ctx_, hotplug_handle_);
    if (ctx_) libusb_exit(ctx_);
  }

  int list(std::vector<UsbDeviceEntry>* out) override {
    if (!ctx_) return LIBUSB_ERROR_OTHER;
    free_list();
    const ssize_t n = libusb_get_device_list(ctx_, &list_);
    if (n < 0) return static_cast<int>(n);
    for (ssize_t i = 0; i < n; ++i) {
      libusb_device_descriptor d{};
      if (libusb_get_device_descriptor(list_[i], &d) != 0) continue;
      UsbDeviceEntry e;
      e.vid = d.idVendor;
      e.pid = d.idProduct;
      e.bus = libusb_get_bus_number(list_[i]);
      e.address = libusb_get_device_address(list_[i]);
      e.index = static_cast<std::size_t>(i);
      libusb_device_handle* h = nullptr;
      if (libusb_open(list_[i], &h) == 0) {  // strings need an open handle (may be refused)
        e.serial = string(h, d.iSerialNumber);
        e.manufacturer = string(h, d.iManufacturer);
        e.product = string(h, d.iProduct);
        libusb_close(h);
      }
      out->push_back(e);
    }
    return 0;
  }

  int open(const UsbDeviceEntry& d) override {
    close();
    if (!list_) return LIBUSB_ERROR_NOT_FOUND;
    const int r = libusb_open(list_[d.index], &handle_);
    if (r != 0) handle_ = nullptr;
    return r;
  }

  int claim(int interface) override {
    libusb_set_auto_detach_kernel_driver(handle_, 1);
    const int r = libusb_claim_interface(handle_, interface);
    if (r == 0) interface_ = interface;
    return r;
  }

  int submit_in(int slot, std::uint8_t endpoint, int length) override {
    if (slot < 0) return LIBUSB_ERROR_INVALID_PARAM;
    if (static_cast<std::size_t>(slot) >= slots_.size())
      slots_.resize(static_cast<std::size_t>(slot) + 1);
    auto& s = slots_[static_cast<std::size_t>(slot)];
    if (!s.transfer) s.transfer = libusb_alloc_transfer(0);
    s.buffer.resize(static_cast<std::size_t>(length));
    s.owner = this;
    s.slot = slot;
    libusb_fill_bulk_transfer(s.transfer, handle_, endpoint, s.buffer.data(), length,
                              &LibusbApi::on_transfer, &s, 0);
    const int r = libusb_submit_transfer(s.transfer);
    s.in_flight = r == 0;
    return r;
  }

  int handle_events(int timeout_ms, const Completion& done) override {
    timeval tv{timeout_ms / 1000, (timeout_ms % 1000) * 1000};
    done_ = &done;
    const int r = libusb_handle_events_timeout_completed(ctx_, &tv, nullptr);
    done_ = nullptr;
    return r;
  }

  int bulk_out(std::uint8_t endpoint, const std::uint8_t* data, int length, int* transferred,
               int timeout_ms) override {
    return libusb_bulk_transfer(handle_, endpoint, const_cast<std::uint8_t*>(data), length,
                                transferred, static_cast<unsigned>(timeout_ms));
  }

  void close() override {
    if (!handle_) return;
    for (auto& s : slots_)
      if (s.transfer && s.in_flight) libusb_cancel_transfer(s.transfer);
    // Let the cancellations complete before the buffers go.
    for (int i = 0; i < 50 && any_in_flight(); ++i) {
      timeval tv{0, 10000};
      libusb_handle_events_timeout_completed(ctx_, &tv, nullptr);
    }
    for (auto& s : slots_)
      if (s.transfer && !s.in_flight) {
        libusb_free_transfer(s.transfer);
        s.transfer = nullptr;
      }
    if (interface_ >= 0) libusb_release_interface(handle_, interface_);
    interface_ = -1;
    libusb_close(handle_);
    handle_ = nullptr;
  }

  bool hotplug_supported() override { return hotplug_; }
  bool take_arrival() override {
    if (ctx_ && !handle_) {  // nobody runs the event loop while disconnected
      timeval tv{0, 0};
      libusb_handle_events_timeout_completed(ctx_, &tv, nullptr);
    }
    return arrived_.exchange(false);
  }
  std::string error_name(int code) override { return libusb_error_name(code); }

 private:
  struct Slot {
    libusb_transfer* transfer = nullptr;
    std::vector<std::uint8_t> buffer;
    LibusbApi* owner = nullptr;
    int slot = 0;
    bool in_flight = false;
  };
  static void LIBUSB_CALL on_transfer(libusb_transfer* t) {
    auto* s = static_cast<Slot*>(t->user_data);
    s->in_flight = false;
    if (s->owner->done_) (*s->owner->done_)(s->slot, t->status, t->buffer, t->actual_length);
  }
  static int LIBUSB_CALL on_hotplug(libusb_context*, libusb_device*, libusb_hotplug_event,
                                    void* self) {
    static_cast<LibusbApi*>(self)->arrived_ = true;
    return 0;
  }
  bool any_in_flight() const {
    for (const auto& s : slots_)
      if (s.in_flight) return true;
    return false;
  }
  static std::string string(libusb_device_handle* h, std::uint8_t index) {
    if (!index) return {};
    std::array<unsigned char, 128> buf{};
    const int n =
        libusb_get_string_descriptor_ascii(h, index, buf.data(), static_cast<int>(buf.size()));
    return n > 0 ? std::string(reinterpret_cast<char*>(buf.data()), static_cast<std::size_t>(n))
                 : std::string();
  }
  void free_list() {
    if (list_) libusb_free_device_list(list_, 1);
    list_ = nullptr;
  }

  libusb_context* ctx_ = nullptr;
  libusb_device** list_ = nullptr;
  libusb_device_handle* handle_ = nullptr;
  int interface_ = -1;
  std::vector<Slot> slots_;
  const Completion* done_ = nullptr;
  bool hotplug_ = false;
  libusb_hotplug_callback_handle hotplug_handle_{};
  std::atomic<bool> arrived_{false};
};

}  // namespace

std::unique_ptr<UsbApi> make_libusb_api(std::uint16_t vid, std::uint16_t pid) {
  return std::make_unique<LibusbApi>(vid, pid);
}

}  // namespace toonstage::drivers::hub
