# sim/: simulated backends for every driver interface, the hub firmware emulator, the simulated
# performer and stage. Always built.
file(GLOB _sim_dirs LIST_DIRECTORIES true "${CMAKE_CURRENT_SOURCE_DIR}/*")
foreach(dir ${_sim_dirs})
  if(IS_DIRECTORY "${dir}" AND EXISTS "${dir}/CMakeLists.txt")
    add_subdirectory("${dir}")
  endif()
endforeach()
