# core/: pure algorithms and data types. Each area is its own static library so that a change in
# one does not rebuild the others, and so the dependency rules are visible in target links:
# no core library links a driver, sim or firmware-host library (checked in tests/layering).
foreach(area common motion filter stretch surface appearance render stage)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt")
    add_subdirectory(${area})
  endif()
endforeach()
