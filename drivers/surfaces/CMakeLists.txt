#Surface sources(a dense captured surface, paper §4) : the interface and file playback.
toonstage_library(toonstage_drivers_surfaces SOURCES surface_playback.cpp DEPS
                      toonstage_drivers_common toonstage_core_stage toonstage_core_surface
                          toonstage_core_common Threads::Threads PRIVATE_DEPS
                              nlohmann_json::nlohmann_json)
