# Project-wide compile settings and the helpers every folder uses to declare its targets.

add_library(toonstage_warnings INTERFACE)
target_compile_options(toonstage_warnings INTERFACE -Wall -Wextra -Wpedantic -Wnon-virtual-dtor
                                                    -Wcast-align -Wunused -Woverloaded-virtual)
if(TOONSTAGE_WERROR)
  target_compile_options(toonstage_warnings INTERFACE -Werror)
endif()

if(TOONSTAGE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(TOONSTAGE_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()
if(TOONSTAGE_FUZZ)
  # Coverage instrumentation for every library the fuzz targets reach; the targets themselves
  # add -fsanitize=fuzzer (libFuzzer's main) at link time (tests/fuzz/CMakeLists.txt).
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TOONSTAGE_FUZZ needs clang (CC=clang CXX=clang++, see scripts/fuzz.sh)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# toonstage_library(NAME SOURCES ... [DEPS ...] [PRIVATE_DEPS ...])
# Headers are included from the repository root ("core/motion/bvh.hpp"), so every include
# names the layer it comes from and the dependency rules can be checked by reading them.
function(toonstage_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE toonstage_warnings ${ARG_PRIVATE_DEPS})
endfunction()

function(toonstage_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE toonstage_warnings ${ARG_DEPS})
endfunction()

# toonstage_test(NAME SOURCES ... DEPS ... LABELS ...): one GoogleTest binary, its cases
# discovered into CTest with the given labels (unit, sim, network, browser, slow, data).
function(toonstage_test name)
  # RUN_SERIAL: tests that run a whole stage and check its real-time behaviour (zero drops,
  # latency) must not share the 2 cores with other tests.
  cmake_parse_arguments(ARG "RUN_SERIAL" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 120)
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE toonstage_warnings toonstage_testsupport ${ARG_DEPS}
                                        GTest::gtest GTest::gmock GTest::gtest_main)
  set(_serial "")
  if(ARG_RUN_SERIAL)
    set(_serial RUN_SERIAL TRUE)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT}
                       ${_serial} DISCOVERY_TIMEOUT 60)
endfunction()

function(toonstage_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  if(NOT TOONSTAGE_BUILD_BENCHMARKS)
    return()
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE toonstage_warnings ${ARG_DEPS} benchmark::benchmark)
endfunction()
