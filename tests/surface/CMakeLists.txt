toonstage_test(toonstage_performer_tests
  SOURCES performer_test.cpp
  DEPS toonstage_sim_performer
  LABELS unit)
toonstage_test(toonstage_skinning_tests
  SOURCES skinning_test.cpp
  DEPS toonstage_core_surface toonstage_sim_performer
  LABELS unit)
toonstage_test(toonstage_cage_tests
  SOURCES cage_test.cpp
  DEPS toonstage_core_surface toonstage_sim_performer
  LABELS unit)
toonstage_test(toonstage_coordinates_tests
  SOURCES coordinates_test.cpp
  DEPS toonstage_core_surface toonstage_sim_performer
  LABELS unit)
toonstage_test(toonstage_cage_filter_tests
  SOURCES cage_filter_test.cpp
  DEPS toonstage_core_surface toonstage_sim_performer
  LABELS unit)
toonstage_test(toonstage_mesh_io_tests
  SOURCES mesh_io_test.cpp mesh_test.cpp
  DEPS toonstage_core_surface toonstage_sim_performer
  LABELS unit data)
toonstage_test(toonstage_retarget_tests
  SOURCES retarget_test.cpp
  DEPS toonstage_core_surface toonstage_sim_performer
  LABELS unit data)
toonstage_test(toonstage_coordinates_data_tests
  SOURCES coordinates_data_test.cpp
  DEPS toonstage_core_surface
  LABELS data)
# The skin / cage-bind / cage-filter commands end to end (needs the CLI and tests/data).
if(TARGET toonstage)
  add_test(NAME surface.cli_smoke
           COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/cli_smoke.sh" $<TARGET_FILE:toonstage>
                   "${PROJECT_SOURCE_DIR}" "${CMAKE_CURRENT_BINARY_DIR}/cli-smoke")
  set_tests_properties(surface.cli_smoke PROPERTIES LABELS "data" SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()
toonstage_test(toonstage_grid_multigrid_tests
  SOURCES grid_multigrid_test.cpp
  DEPS toonstage_core_surface
  LABELS unit)
# The daemon's default cage resolution (its config) keeps the legs apart.
toonstage_test(toonstage_leg_separation_tests
  SOURCES leg_separation_test.cpp
  DEPS toonstage_host toonstage_core_surface toonstage_sim_performer
  LABELS unit)
# Characters from files: joint maps, the MakeHuman fit (tests/data) and Assimp's own sample rigs
# (glTF 2.0, FBX, Collada), read from the Debian package where it installs them.
toonstage_test(toonstage_character_tests
  SOURCES character_test.cpp
  DEPS toonstage_core_surface toonstage_sim_performer
  LABELS unit data)
if(NOT EXISTS "/usr/share/assimp/models/glTF2/simple_skin/simple_skin.gltf")
  message(WARNING "toonstage_character_tests read Assimp's sample models: install the Debian "
                  "package 'assimp-testmodels' (scripts/install-deps.sh); they fail without it")
endif()
