toonstage_test(toonstage_motion_tests
  SOURCES skeleton_test.cpp bvh_test.cpp c3d_test.cpp marker_set_test.cpp marker_pose_test.cpp
  DEPS toonstage_core_motion
  LABELS unit)
# The same readers on the real third-party files of tests/data.
toonstage_test(toonstage_motion_data_tests
  SOURCES bvh_data_test.cpp c3d_data_test.cpp marker_set_data_test.cpp bvh_assimp_test.cpp
  DEPS toonstage_core_motion assimp::assimp
  LABELS data)
