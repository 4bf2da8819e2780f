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
  SOURCES mesh_io_test.cpp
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
