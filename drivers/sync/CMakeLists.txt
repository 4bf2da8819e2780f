# The sync line: the interface, the pulse/edge logic over a GpioLineApi seam, libgpiod 1.6.
set(_sources gpio_sync_line.cpp)
set(_private "")
if(TOONSTAGE_WITH_GPIOD)
  list(APPEND _sources libgpiod_line.cpp)
  list(APPEND _private PkgConfig::LIBGPIOD)
else()
  list(APPEND _sources no_libgpiod.cpp)
endif()
toonstage_library(toonstage_drivers_sync
  SOURCES ${_sources}
  DEPS toonstage_drivers_common toonstage_core_stage toonstage_core_common Threads::Threads
  PRIVATE_DEPS ${_private})
