// libgpiod 1.6 (the v1 API shipped by Debian 12) behind GpioLineApi.
#include <gpiod.h>

#include <cerrno>
#include <filesystem>

#include "drivers/sync/sync_line.hpp"

namespace toonstage::drivers {
namespace {

class LibgpiodLine final : public GpioLineApi {
 public:
  ~LibgpiodLine() override { release(); }
  int request_output(const std::string& chip, unsigned offset, const std::string& consumer,
                     int initial) override {
    if (int r = get(chip, offset); r < 0) return r;
    if (gpiod_line_request_output(line_, consumer.c_str(), initial) < 0) return fail();
    return 0;
  }
  int request_edges(const std::string& chip, unsigned offset, const std::string& consumer,
                    bool both) override {
    if (int r = get(chip, offset); r < 0) return r;
    const int r = both ? gpiod_line_request_both_edges_events(line_, consumer.c_str())
                       : gpiod_line_request_rising_edge_events(line_, consumer.c_str());
    if (r < 0) return fail();
    return 0;
  }
  int set_value(int v) override { return gpiod_line_set_value(line_, v) < 0 ? -errno : 0; }
  int wait_edge(int timeout_ms) override {
    timespec ts{timeout_ms / 1000, (timeout_ms % 1000) * 1'000'000L};
    const int r = gpiod_line_event_wait(line_, &ts);
    return r < 0 ? -errno : r;
  }
  int read_edge(GpioEdge* e) override {
    gpiod_line_event ev{};
    if (gpiod_line_event_read(line_, &ev) < 0) return -errno;
    e->rising = ev.event_type == GPIOD_LINE_EVENT_RISING_EDGE;
    e->timestamp_ns = static_cast<stage::Nanos>(ev.ts.tv_sec) * 1'000'000'000 + ev.ts.tv_nsec;
    return 0;
  }
  void release() override {
    if (line_) gpiod_line_release(line_);
    line_ = nullptr;
    if (chip_) gpiod_chip_close(chip_);
    chip_ = nullptr;
  }
  std::string chip_label() const override {
    return chip_ ? std::string(gpiod_chip_label(chip_)) : std::string();
  }

 private:
  int get(const std::string& chip, unsigned offset) {
    release();
    chip_ = gpiod_chip_open_lookup(chip.c_str());
    if (!chip_) return errno ? -errno : -ENOENT;
    line_ = gpiod_chip_get_line(chip_, offset);
    if (!line_) return fail();
    return 0;
  }
  int fail() {
    const int e = errno ? errno : EIO;
    release();
    return -e;
  }
  gpiod_chip* chip_ = nullptr;
  gpiod_line* line_ = nullptr;
};

}  // namespace

std::unique_ptr<GpioLineApi> make_libgpiod_line() {
  return std::make_unique<LibgpiodLine>();
}

std::vector<GpioChipEntry> gpio_list_chips() {
  std::vector<GpioChipEntry> out;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
    const auto name = e.path().filename().string();
    if (name.rfind("gpiochip", 0) != 0) continue;
    GpioChipEntry c;
    c.name = name;
    c.path = e.path().string();
    if (gpiod_chip* chip = gpiod_chip_open(c.path.c_str())) {
      c.label = gpiod_chip_label(chip);
      c.lines = gpiod_chip_num_lines(chip);
      gpiod_chip_close(chip);
    }
    out.push_back(c);
  }
  return out;
}

}  // namespace toonstage::drivers
