# drivers/: one folder per device class, each an interface plus its real backends. Simulated
# backends live in sim/. Real backends are compiled in when their TOONSTAGE_WITH_* option is on.
foreach(cls markers cameras sync)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${cls}/CMakeLists.txt")
    add_subdirectory(${cls})
  endif()
endforeach()
