toonstage_test(toonstage_stretch_tests
  SOURCES stretch_solver_test.cpp stretch_clip_test.cpp skeletal_stylizer_test.cpp
  DEPS toonstage_core_stretch
  LABELS unit)
# The stylizer at its defaults on the real clips of tests/data.
toonstage_test(toonstage_stretch_data_tests
  SOURCES stretch_data_test.cpp
  DEPS toonstage_core_stretch toonstage_testsupport
  LABELS data)
