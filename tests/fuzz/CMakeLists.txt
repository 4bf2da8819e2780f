# Fuzzing (issue 8): one libFuzzer target per parser, built by the clang configuration of
# scripts/fuzz.sh (TOONSTAGE_FUZZ=ON), and a gcc regression test that replays every stored input
# (regressions/<target>/ = crash reproducers, seeds/<target>/ = small project-made seeds,
# corpus/<target>/ = a minimised corpus a fuzz run grew from project-made seeds) in the normal
# unit suite. Seeds from the real files of tests/data are cut by scripts/fuzz.sh at run time,
# never stored.

set(_fuzz_targets bvh c3d c3d_params hub config api_json)
set(_fuzz_deps_bvh toonstage_core_motion)
set(_fuzz_deps_c3d toonstage_core_motion)
set(_fuzz_deps_c3d_params toonstage_core_motion)
set(_fuzz_deps_hub toonstage_drivers_markers)
set(_fuzz_deps_config toonstage_host)
set(_fuzz_deps_api_json toonstage_host)

if(TOONSTAGE_FUZZ)
  foreach(t ${_fuzz_targets})
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    target_include_directories(fuzz_${t} PRIVATE "${PROJECT_SOURCE_DIR}")
    target_link_libraries(fuzz_${t} PRIVATE toonstage_warnings ${_fuzz_deps_${t}})
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  endforeach()
  add_custom_target(fuzz_all)
  foreach(t ${_fuzz_targets})
    add_dependencies(fuzz_all fuzz_${t})
  endforeach()
endif()

if(TOONSTAGE_BUILD_TESTS)
  set(_srcs regression_test.cpp)
  set(_deps "")
  foreach(t ${_fuzz_targets})
    list(APPEND _srcs fuzz_${t}.cpp)
    list(APPEND _deps ${_fuzz_deps_${t}})
  endforeach()
  list(REMOVE_DUPLICATES _deps)
  toonstage_test(fuzz_regression SOURCES ${_srcs} DEPS ${_deps} LABELS unit)
  target_compile_definitions(fuzz_regression PRIVATE TOONSTAGE_FUZZ_REGRESSION
                             TOONSTAGE_FUZZ_INPUTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
endif()
