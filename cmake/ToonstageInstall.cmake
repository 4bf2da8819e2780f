# `cmake --install` lays toonstage out as a Debian package would under the prefix:
#   PREFIX/bin/toonstaged, PREFIX/bin/toonstage
#   PREFIX/lib/systemd/system/toonstaged.service   (ExecStart= names PREFIX/bin/toonstaged)
#   PREFIX/lib/sysusers.d/toonstage.conf, PREFIX/lib/tmpfiles.d/toonstage.conf
#   PREFIX/lib/udev/rules.d/70-toonstage.rules
#   PREFIX/share/toonstage/config/ (the example stage, marker sets, toon maps, calibrations)
#   PREFIX/share/doc/toonstage/ (the docs the unit's Documentation= points at)
# The package layout is `--prefix /usr` (what systemd/toonstaged.service names verbatim). Under
# CMake's default /usr/local every file still lands where systemd, systemd-sysusers,
# systemd-tmpfiles and udev look (each searches PREFIX/lib/<dir> for /usr/local), and the
# installed unit's ExecStart= and Documentation= are rewritten to the prefix the install runs
# with (`cmake --install --prefix P` included), so the unit always starts the installed binary.
# The unit, sysusers, tmpfiles and udev files go to PREFIX/lib, never to the multiarch libdir.
include(GNUInstallDirs)

set(TOONSTAGE_UNIT_DIR "lib/systemd/system" CACHE STRING "systemd unit directory (relative: under the prefix)")
set(TOONSTAGE_SYSUSERS_DIR "lib/sysusers.d" CACHE STRING "sysusers.d directory")
set(TOONSTAGE_TMPFILES_DIR "lib/tmpfiles.d" CACHE STRING "tmpfiles.d directory")
set(TOONSTAGE_UDEV_RULES_DIR "lib/udev/rules.d" CACHE STRING "udev rules directory")

install(TARGETS toonstaged toonstage RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")

# The unit: the source names /usr/bin/toonstaged (the package path, which `systemd-analyze
# security --offline` and the e2e verify test read); the install writes the prefix's.
set(_unit_out "${PROJECT_BINARY_DIR}/install/toonstaged.service")
install(CODE "
  file(READ \"${PROJECT_SOURCE_DIR}/systemd/toonstaged.service\" _unit)
  set(_bin \"${CMAKE_INSTALL_BINDIR}\")
  if(NOT IS_ABSOLUTE \"\${_bin}\")
    set(_bin \"\${CMAKE_INSTALL_PREFIX}/\${_bin}\")
  endif()
  set(_doc \"${CMAKE_INSTALL_DOCDIR}\")
  if(NOT IS_ABSOLUTE \"\${_doc}\")
    set(_doc \"\${CMAKE_INSTALL_PREFIX}/\${_doc}\")
  endif()
  string(REPLACE \"ExecStart=/usr/bin/toonstaged\" \"ExecStart=\${_bin}/toonstaged\" _unit \"\${_unit}\")
  string(REPLACE \"Documentation=file:///usr/share/doc/toonstage/\" \"Documentation=file://\${_doc}/\" _unit \"\${_unit}\")
  file(WRITE \"${_unit_out}\" \"\${_unit}\")
")
install(FILES "${_unit_out}" DESTINATION "${TOONSTAGE_UNIT_DIR}")
install(FILES systemd/toonstage.sysusers DESTINATION "${TOONSTAGE_SYSUSERS_DIR}"
        RENAME toonstage.conf)
install(FILES systemd/toonstage.tmpfiles DESTINATION "${TOONSTAGE_TMPFILES_DIR}"
        RENAME toonstage.conf)
install(FILES systemd/70-toonstage.rules DESTINATION "${TOONSTAGE_UDEV_RULES_DIR}")

install(FILES config/stage-example.yaml config/sim-stage.yaml config/README.md
        DESTINATION "${CMAKE_INSTALL_DATADIR}/toonstage/config")
install(DIRECTORY config/marker-sets config/toonmaps config/calib
        DESTINATION "${CMAKE_INSTALL_DATADIR}/toonstage/config")
install(FILES README.md docs/configuration.md docs/architecture.md docs/hub-protocol.md
        DESTINATION "${CMAKE_INSTALL_DOCDIR}")
install(FILES systemd/README.md DESTINATION "${CMAKE_INSTALL_DOCDIR}" RENAME systemd.md)
