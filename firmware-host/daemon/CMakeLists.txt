toonstage_executable(toonstaged
  SOURCES main.cpp
  DEPS toonstage_core_common CLI11::CLI11)
install(TARGETS toonstaged RUNTIME DESTINATION bin)
