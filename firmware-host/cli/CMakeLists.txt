# The toonstage CLI. Each subcommand is one cmd_*.cpp that registers itself (see command.hpp);
# they are compiled straight into the executable so their static registrars always run.
file(GLOB TOONSTAGE_CLI_COMMANDS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp")
toonstage_executable(toonstage
  SOURCES main.cpp ${TOONSTAGE_CLI_COMMANDS}
  DEPS toonstage_cli_deps)
# Every library a command may use; later issues add theirs here.
add_library(toonstage_cli_deps INTERFACE)
target_link_libraries(toonstage_cli_deps INTERFACE toonstage_core_common CLI11::CLI11
                                                nlohmann_json::nlohmann_json)
foreach(lib toonstage_core_motion toonstage_core_filter toonstage_core_stretch
            toonstage_core_surface toonstage_core_appearance toonstage_core_render
            toonstage_core_stage toonstage_drivers toonstage_sim toonstage_sim_performer toonstage_host)
  if(TARGET ${lib})
    target_link_libraries(toonstage_cli_deps INTERFACE ${lib})
  endif()
endforeach()
