# Installing hexapodd on a beamline computer: `cmake --install BUILD` (GNUInstallDirs,
# DESTDIR honoured) and the Debian package (`cmake --build BUILD --target package`,
# or `make package` at the top). docs/operations.md, "As a service".
#
#   PREFIX/bin          galil-sim hexapod-console hexapod-scan hexapod-kin hexapod-plan hexapod-token
#   PREFIX/sbin         hexapodd
#   PREFIX/share/man    their man pages (help2man, from --help)
#   PREFIX/share/doc/hexapodd   README.md, docs/*.md
#   PREFIX/lib/python3/dist-packages/hexapod_client   the Python client
#   ETC/hexapodd        hexapodd.json, m3.json, galil-m3.json (Debian conffiles)
#   VAR/lib/hexapodd    the state directory (properties, the instance lock)
#   UNITS               hexapodd.service, hexapodd@.service
# With the prefix /usr (the package's), ETC is /etc, VAR /var and UNITS
# /lib/systemd/system; with any other prefix they are PREFIX/etc, PREFIX/var and
# PREFIX/lib/systemd/system. They are chosen when installing, not when configuring,
# so one build tree installs to /usr/local and packages for /usr.
include(GNUInstallDirs)

set(HEXAPOD_PROGRAMS galil-sim hexapod-console hexapod-scan hexapod-kin hexapod-plan hexapod-token)
foreach(program hexapodd ${HEXAPOD_PROGRAMS})
  if(NOT TARGET ${program})
    message(FATAL_ERROR "packaging: the program ${program} is not built (every program is installed)")
  endif()
endforeach()
install(TARGETS ${HEXAPOD_PROGRAMS} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS hexapodd RUNTIME DESTINATION ${CMAKE_INSTALL_SBINDIR})

install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
file(GLOB HEXAPOD_DOCS ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${HEXAPOD_DOCS} DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES debian/copyright DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/clients/python/hexapod_client DESTINATION lib/python3/dist-packages
        FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)

# Man pages from each program's --help (help2man), compressed as Debian wants them.
find_program(HELP2MAN help2man)
find_program(GZIP gzip REQUIRED)
set(HEXAPOD_MAN_PAGES)
if(HELP2MAN)
  set(man_hexapodd "device server for beamline hexapods")
  set(man_galil-sim "emulator of a Galil DMC-4080 driving the simulated M3 hexapod")
  set(man_hexapod-console "console of hexapodd, with line editing and a live watch")
  set(man_hexapod-scan "SPEC-style step scans through hexapodd")
  set(man_hexapod-kin "inverse and forward kinematics of a hexapod")
  set(man_hexapod-plan "plan a straight-line hexapod move")
  set(man_hexapod-token "make, list and remove login tokens of hexapodd")
  foreach(program hexapodd ${HEXAPOD_PROGRAMS})
    set(section 1)
    if(program STREQUAL "hexapodd")
      set(section 8)
    endif()
    set(page ${CMAKE_CURRENT_BINARY_DIR}/man/${program}.${section})
    add_custom_command(
      OUTPUT ${page}.gz
      COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_CURRENT_BINARY_DIR}/man
      COMMAND ${HELP2MAN} --no-info --no-discard-stderr --version-string=${PROJECT_VERSION} --section=${section}
              "--name=${man_${program}}" --output=${page} $<TARGET_FILE:${program}>
      COMMAND ${GZIP} -9nf ${page}
      DEPENDS ${program}
      COMMENT "man page of ${program}"
      VERBATIM)
    list(APPEND HEXAPOD_MAN_PAGES ${page}.gz)
    install(FILES ${page}.gz DESTINATION ${CMAKE_INSTALL_MANDIR}/man${section})
  endforeach()
  add_custom_target(hexapod_man_pages ALL DEPENDS ${HEXAPOD_MAN_PAGES})
else()
  message(WARNING "help2man not found: no man pages are installed (scripts/install-deps.sh installs it)")
endif()

# The Debian changelog, compressed (lintian: debian-changelog-file-missing otherwise).
set(HEXAPOD_CHANGELOG ${CMAKE_CURRENT_BINARY_DIR}/changelog.Debian.gz)
add_custom_command(OUTPUT ${HEXAPOD_CHANGELOG}
                   COMMAND ${GZIP} -9nc ${CMAKE_CURRENT_SOURCE_DIR}/debian/changelog > ${HEXAPOD_CHANGELOG}
                   DEPENDS debian/changelog)
add_custom_target(hexapod_changelog ALL DEPENDS ${HEXAPOD_CHANGELOG})
install(FILES ${HEXAPOD_CHANGELOG} DESTINATION ${CMAKE_INSTALL_DOCDIR})

# /etc, /var and the units: placed by install_system_files.cmake at install time.
install(CODE "set(HEXAPOD_SOURCE_DIR \"${PROJECT_SOURCE_DIR}\")
set(HEXAPOD_PACKAGING_DIR \"${CMAKE_CURRENT_SOURCE_DIR}\")
set(HEXAPOD_STAGING_DIR \"${CMAKE_CURRENT_BINARY_DIR}/units\")
set(HEXAPOD_SBIN_REL \"${CMAKE_INSTALL_SBINDIR}\")
set(HEXAPOD_DOC_REL \"${CMAKE_INSTALL_DOCDIR}\")")
install(SCRIPT install_system_files.cmake)

# ---- the Debian package ----------------------------------------------------------
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME hexapodd)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR "hexapodd")
set(HEXAPOD_PACKAGE_CONTACT "hexapodd maintainers <hexapodd-maintainers@example.org>"
    CACHE STRING "The Maintainer field of the Debian package")
set(CPACK_PACKAGE_CONTACT ${HEXAPOD_PACKAGE_CONTACT})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "device server for synchrotron beamline hexapods")
# The synopsis is CPACK_PACKAGE_DESCRIPTION_SUMMARY; this is the extended description.
string(CONCAT CPACK_DEBIAN_PACKAGE_DESCRIPTION
    "hexapodd serves the six virtual axes (x, y, z, theta, phi, psi) of Stewart\n"
    "platforms over TCP, as JSON lines and a text console, and moves them in\n"
    "validated straight lines through a Galil DMC controller or its simulator.\n"
    "The package has the daemon and its systemd units, the console, the scan\n"
    "client, the Galil emulator, the kinematics tools and the Python client.")
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # hexapodd_0.1.0_amd64.deb
set(CPACK_DEBIAN_PACKAGE_RELEASE 1)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)  # Depends: from dpkg-shlibdeps over the programs
set(CPACK_DEBIAN_PACKAGE_DEPENDS "passwd")  # useradd, userdel in the maintainer scripts
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "python3")  # the Python client
set(CPACK_DEBIAN_PACKAGE_HOMEPAGE "")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${CMAKE_CURRENT_SOURCE_DIR}/debian/conffiles ${CMAKE_CURRENT_SOURCE_DIR}/debian/postinst
    ${CMAKE_CURRENT_SOURCE_DIR}/debian/prerm ${CMAKE_CURRENT_SOURCE_DIR}/debian/postrm)
set(CPACK_STRIP_FILES TRUE)
# Files outside /usr (/etc, /var, /lib/systemd): install into the staging tree with
# DESTDIR and the real prefix, so that install_system_files.cmake sees /usr.
set(CPACK_SET_DESTDIR ON)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_INSTALL_PREFIX /usr)
set(CPACK_OUTPUT_FILE_PREFIX ${PROJECT_BINARY_DIR}/packages)
include(CPack)
