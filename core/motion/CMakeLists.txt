# Motion data: skeleton model + FK, BVH and C3D I/O, marker sets and markers-to-skeleton.
# The default CMU marker set is compiled in from config/marker-sets/cmu-31.yaml.
set(_cmu31 "${PROJECT_SOURCE_DIR}/config/marker-sets/cmu-31.yaml")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${_cmu31}")
file(READ "${_cmu31}" TOONSTAGE_CMU31_YAML)
configure_file(cmu31_marker_set.cpp.in "${CMAKE_CURRENT_BINARY_DIR}/cmu31_marker_set.cpp" @ONLY)
toonstage_library(toonstage_core_motion
  SOURCES skeleton.cpp bvh.cpp c3d.cpp marker_set.cpp marker_pose.cpp
          "${CMAKE_CURRENT_BINARY_DIR}/cmu31_marker_set.cpp"
  DEPS toonstage_core_common Eigen3::Eigen
  # yaml-cpp parses marker-set files only (a pure parser: no device, socket or thread).
  PRIVATE_DEPS yaml-cpp)
