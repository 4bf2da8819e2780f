toonstage_test(toonstage_stretch_tests
  SOURCES stretch_solver_test.cpp stretch_clip_test.cpp skeletal_stylizer_test.cpp
  DEPS toonstage_core_stretch
  LABELS unit)
