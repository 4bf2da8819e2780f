include(GoogleTest)

# Shared test helpers: where the real sample files are (tests/data), temporary directories,
# small fixtures.
add_library(toonstage_testsupport STATIC support/test_data.cpp)
target_include_directories(toonstage_testsupport PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(toonstage_testsupport PUBLIC GTest::gtest toonstage_core_common)
target_compile_definitions(toonstage_testsupport PRIVATE
  TOONSTAGE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TOONSTAGE_BINARY_DIR="${PROJECT_BINARY_DIR}")

# The dependency rules of docs/architecture.md, checked on every include line of the tree.
add_test(NAME layering.includes
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/layering/check_includes.sh" "${PROJECT_SOURCE_DIR}")
set_tests_properties(layering.includes PROPERTIES LABELS "unit")
# ... and on the target link graph (a configure-time record, see below).
add_test(NAME layering.links
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/layering/check_links.sh"
                 "${PROJECT_BINARY_DIR}/layering-links.txt")
set_tests_properties(layering.links PROPERTIES LABELS "unit")

# The install is a service's (tests/install/check_install.sh: files in place, the installed unit
# verifies), and scripts/install-deps.sh installs what the configure step asks for.
# A build tree that did not build the binaries (the sanitizer builds of scripts/test.sh build a
# few test targets only) reports the test skipped.
add_test(NAME install.service
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/install/check_install.sh" "${PROJECT_BINARY_DIR}"
                 "$<TARGET_FILE:toonstaged>" "$<TARGET_FILE:toonstage>")
set_tests_properties(install.service PROPERTIES LABELS "unit" TIMEOUT 120 SKIP_RETURN_CODE 77)
add_test(NAME install.deps
         COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/install/check_deps.sh" "${PROJECT_SOURCE_DIR}")
set_tests_properties(install.deps PROPERTIES LABELS "unit")

# Every area keeps its tests in tests/<area>/ and its benchmarks in tests/bench/<area>/.
file(GLOB _test_dirs LIST_DIRECTORIES true "${CMAKE_CURRENT_SOURCE_DIR}/*"
                                          "${CMAKE_CURRENT_SOURCE_DIR}/bench/*")
foreach(dir ${_test_dirs})
  if(IS_DIRECTORY "${dir}" AND EXISTS "${dir}/CMakeLists.txt")
    add_subdirectory("${dir}")
  endif()
endforeach()
