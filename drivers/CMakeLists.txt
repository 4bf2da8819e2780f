# drivers/: one folder per device class, each an interface plus its real backends. Simulated
# backends live in sim/. Real backends are compiled in when their TOONSTAGE_WITH_* option is on.
foreach(cls common markers cameras sync surfaces factory)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${cls}/CMakeLists.txt")
    add_subdirectory(${cls})
  endif()
endforeach()

# Everything of drivers/, for the CLI and the daemon.
add_library(toonstage_drivers INTERFACE)
foreach(lib toonstage_drivers_common toonstage_drivers_markers toonstage_drivers_cameras
            toonstage_drivers_sync toonstage_drivers_surfaces toonstage_drivers_factory)
  if(TARGET ${lib})
    target_link_libraries(toonstage_drivers INTERFACE ${lib})
  endif()
endforeach()
