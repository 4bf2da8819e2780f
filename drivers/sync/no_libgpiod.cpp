// Built without libgpiod (TOONSTAGE_WITH_GPIOD=OFF): the gpiod backend reports itself absent.
#include "drivers/sync/sync_line.hpp"

namespace toonstage::drivers {
std::unique_ptr<GpioLineApi> make_libgpiod_line() {
  return nullptr;
}
std::vector<GpioChipEntry> gpio_list_chips() {
  return {};
}
}  // namespace toonstage::drivers
