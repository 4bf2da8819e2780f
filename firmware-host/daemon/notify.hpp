#pragma once
// systemd integration through libsystemd: READY/STATUS/STOPPING/RELOADING and the watchdog.
// Outside systemd (no $NOTIFY_SOCKET) every call is a cheap no-op.
#include <cstdint>
#include <string>

namespace toonstage::host {

class SystemdNotifier {
 public:
  SystemdNotifier();
  bool under_systemd() const { return enabled_; }
  // The watchdog period systemd asked for (0 = none). Feed at half of it.
  std::uint64_t watchdog_usec() const { return watchdog_usec_; }
  void ready(const std::string& status);
  void status(const std::string& status);
  void reloading();
  void stopping();
  void watchdog();

 private:
  bool enabled_ = false;
  std::uint64_t watchdog_usec_ = 0;
};

}  // namespace toonstage::host
