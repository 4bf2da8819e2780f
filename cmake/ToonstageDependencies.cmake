# Every dependency comes from a Debian package. A missing one stops the configure with the
# name of the package that provides it.
include(FindPkgConfig)

macro(toonstage_find_package name debian_package)
  find_package(${name} ${ARGN} QUIET)
  if(NOT ${name}_FOUND)
    message(FATAL_ERROR "toonstage needs ${name}: install the Debian package '${debian_package}' "
                        "(or run scripts/install-deps.sh as root)")
  endif()
endmacro()

macro(toonstage_pkg_check target module debian_package)
  pkg_check_modules(${target} QUIET IMPORTED_TARGET ${module})
  if(NOT ${target}_FOUND)
    message(FATAL_ERROR "toonstage needs pkg-config module '${module}': install the Debian "
                        "package '${debian_package}' (or run scripts/install-deps.sh as root)")
  endif()
endmacro()

if(NOT PKG_CONFIG_FOUND)
  message(FATAL_ERROR "toonstage needs pkg-config: install the Debian package 'pkg-config'")
endif()

toonstage_find_package(Eigen3 libeigen3-dev 3.3 NO_MODULE)
toonstage_find_package(OpenCV libopencv-dev COMPONENTS core imgproc imgcodecs calib3d videoio features2d aruco)
toonstage_find_package(spdlog libspdlog-dev)
toonstage_find_package(yaml-cpp libyaml-cpp-dev)
toonstage_find_package(CLI11 libcli11-dev)
toonstage_find_package(nlohmann_json nlohmann-json3-dev)
toonstage_find_package(assimp libassimp-dev)
toonstage_find_package(Threads build-essential)
# The take journal checksums its records with zlib's crc32.
toonstage_find_package(ZLIB zlib1g-dev)

toonstage_pkg_check(EGL egl libegl-dev)
toonstage_pkg_check(GLESV2 glesv2 libgles-dev)
toonstage_pkg_check(LIBLO liblo liblo-dev)
toonstage_pkg_check(HTTPLIB cpp-httplib libcpp-httplib-dev)
toonstage_pkg_check(LIBSYSTEMD libsystemd libsystemd-dev)

# CHOLMOD (SuiteSparse 5 in Debian 12 ships neither CMake nor pkg-config files).
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse)
find_library(CHOLMOD_LIBRARY cholmod)
if(NOT CHOLMOD_INCLUDE_DIR OR NOT CHOLMOD_LIBRARY)
  message(FATAL_ERROR "toonstage needs CHOLMOD: install the Debian package 'libsuitesparse-dev'")
endif()
add_library(toonstage_cholmod INTERFACE)
target_include_directories(toonstage_cholmod SYSTEM INTERFACE ${CHOLMOD_INCLUDE_DIR})
target_link_libraries(toonstage_cholmod INTERFACE ${CHOLMOD_LIBRARY})

if(TOONSTAGE_WITH_LIBUSB)
  toonstage_pkg_check(LIBUSB libusb-1.0 libusb-1.0-0-dev)
endif()
# V4L2 needs no library: the backend uses the kernel's ioctls (linux/videodev2.h, linux-libc-dev).
if(TOONSTAGE_WITH_ARAVIS)
  toonstage_pkg_check(ARAVIS aravis-0.8 libaravis-dev)
endif()
if(TOONSTAGE_WITH_GPIOD)
  toonstage_pkg_check(LIBGPIOD libgpiod libgpiod-dev)
endif()

if(TOONSTAGE_BUILD_TESTS)
  toonstage_find_package(GTest libgtest-dev)
endif()
if(TOONSTAGE_BUILD_BENCHMARKS)
  toonstage_find_package(benchmark libbenchmark-dev)
endif()
