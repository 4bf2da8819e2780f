# sim/: simulated backends for every driver interface, the hub firmware emulator, the simulated
# performer and stage. Always built.
file(GLOB _sim_dirs LIST_DIRECTORIES true "${CMAKE_CURRENT_SOURCE_DIR}/*")
# The stage model links the others: configure it last.
list(SORT _sim_dirs)
list(FILTER _sim_dirs EXCLUDE REGEX "/stage$")
list(APPEND _sim_dirs "${CMAKE_CURRENT_SOURCE_DIR}/stage")
foreach(dir ${_sim_dirs})
  if(IS_DIRECTORY "${dir}" AND EXISTS "${dir}/CMakeLists.txt")
    add_subdirectory("${dir}")
  endif()
endforeach()

# Everything of sim/, for the CLI and the daemon.
add_library(toonstage_sim INTERFACE)
foreach(lib toonstage_sim_stage toonstage_sim_hub toonstage_sim_cameras toonstage_sim_sync
            toonstage_sim_usb toonstage_sim_v4l2 toonstage_sim_performer)
  if(TARGET ${lib})
    target_link_libraries(toonstage_sim INTERFACE ${lib})
  endif()
endforeach()
