# An emulated USB bus (hub emulators behind the libusb transport's UsbApi seam).
if(TOONSTAGE_WITH_LIBUSB)
  toonstage_library(toonstage_sim_usb
    SOURCES emulated_usb_bus.cpp
    DEPS toonstage_sim_hub toonstage_drivers_markers)
endif()
