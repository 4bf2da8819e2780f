cmake_minimum_required(VERSION 3.25)
project(toonstage VERSION 0.1.0 DESCRIPTION "Live cartoon preview runtime for motion-capture stages"
        LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  # The demo and the benchmarks want optimised code; the sanitizer build sets its own type.
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TOONSTAGE_WERROR "Treat warnings in project code as errors" ON)
option(TOONSTAGE_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(TOONSTAGE_TSAN "Build with ThreadSanitizer" OFF)
option(TOONSTAGE_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(TOONSTAGE_BUILD_TESTS "Build the test suite" ON)
option(TOONSTAGE_BUILD_BENCHMARKS "Build the Google Benchmark binaries" ON)
# Real device backends. The simulated backends are always built, so the tree builds and tests
# with no hardware; these only decide whether the real ones are compiled in.
option(TOONSTAGE_WITH_LIBUSB "USB marker hub backend (libusb)" ON)
option(TOONSTAGE_WITH_V4L2 "V4L2 camera backend" ON)
option(TOONSTAGE_WITH_ARAVIS "GigE/USB3 Vision camera backend (Aravis)" ON)
option(TOONSTAGE_WITH_GPIOD "GPIO sync backend (libgpiod 1.6)" ON)

# ccache, when installed, spares the many build trees (release, sanitizers, fuzz) recompiling
# identical translation units.
option(TOONSTAGE_CCACHE "Compile through ccache when it is installed" ON)
find_program(TOONSTAGE_CCACHE_PROGRAM ccache)
if(TOONSTAGE_CCACHE AND TOONSTAGE_CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER "${TOONSTAGE_CCACHE_PROGRAM}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${TOONSTAGE_CCACHE_PROGRAM}")
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(ToonstageDependencies)
include(ToonstageTargets)

add_subdirectory(core)
add_subdirectory(drivers)
add_subdirectory(sim)
add_subdirectory(firmware-host)
include(ToonstageInstall)

if(TOONSTAGE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
# The libFuzzer targets (clang build, see scripts/fuzz.sh). With the test suite on, tests/ picks
# tests/fuzz up itself (it also holds the gcc regression test of the fuzzers' inputs).
if(TOONSTAGE_FUZZ AND NOT TOONSTAGE_BUILD_TESTS)
  add_subdirectory(tests/fuzz)
endif()

# Record every target's direct link libraries for tests/layering/check_links.sh.
function(toonstage_collect_targets dir out)
  get_property(targets DIRECTORY "${dir}" PROPERTY BUILDSYSTEM_TARGETS)
  get_property(subdirs DIRECTORY "${dir}" PROPERTY SUBDIRECTORIES)
  foreach(sub ${subdirs})
    toonstage_collect_targets("${sub}" sub_targets)
    list(APPEND targets ${sub_targets})
  endforeach()
  set(${out} ${targets} PARENT_SCOPE)
endfunction()
toonstage_collect_targets("${PROJECT_SOURCE_DIR}" _all_targets)
set(_link_record "")
foreach(t ${_all_targets})
  get_target_property(_type ${t} TYPE)
  if(_type STREQUAL "INTERFACE_LIBRARY")
    get_target_property(_libs ${t} INTERFACE_LINK_LIBRARIES)
  else()
    get_target_property(_libs ${t} LINK_LIBRARIES)
  endif()
  if(NOT _libs)
    set(_libs "")
  endif()
  list(JOIN _libs " " _libs_text)
  string(APPEND _link_record "${t}: ${_libs_text}\n")
endforeach()
file(WRITE "${PROJECT_BINARY_DIR}/layering-links.txt" "${_link_record}")
