# Marker sources: the interface, the marker hub (wire codec shared with sim/'s emulator, the
# transport-independent session, fd and libusb transports) and file playback.
set(_sources marker_source.cpp hub/hub_protocol.cpp hub/fd_transport.cpp hub/hub_source.cpp
             playback/playback_source.cpp)
set(_deps toonstage_drivers_common toonstage_core_stage toonstage_core_motion toonstage_core_common
          Threads::Threads)
set(_private "")
if(TOONSTAGE_WITH_LIBUSB)
  list(APPEND _sources hub/usb_transport.cpp hub/libusb_api.cpp)
  list(APPEND _deps PkgConfig::LIBUSB)  # public: the UsbApi codes are libusb's
endif()
toonstage_library(toonstage_drivers_markers SOURCES ${_sources} DEPS ${_deps} PRIVATE_DEPS ${_private})
if(TOONSTAGE_WITH_LIBUSB)
  target_compile_definitions(toonstage_drivers_markers PUBLIC TOONSTAGE_HAVE_LIBUSB=1)
endif()
