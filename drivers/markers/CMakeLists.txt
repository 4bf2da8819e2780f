# Marker sources: the interface, the marker hub (wire codec shared with sim/'s emulator, the
# transport-independent session, fd and libusb transports) and file playback.
set(_sources marker_source.cpp hub/hub_protocol.cpp hub/fd_transport.cpp hub/hub_source.cpp)
set(_deps toonstage_drivers_common toonstage_core_stage toonstage_core_common Threads::Threads)
toonstage_library(toonstage_drivers_markers SOURCES ${_sources} DEPS ${_deps})
