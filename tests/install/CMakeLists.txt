# Installing: cmake --install into a DESTDIR, the systemd units, the Debian package.
# The package test builds the .deb with CPack (strip, compress, lintian: tens of
# seconds): release builds only; the sanitizer build runs the DESTDIR and unit tests.
if(TARGET hexapodd)
  hexapod_add_test(install_tests
    SOURCES install_test.cpp
    LIBS hexapod_test_process
    LABELS install
    TIMEOUT 600)
  add_dependencies(install_tests hexapodd hexapod_man_pages hexapod_changelog)
  if(NOT HEXAPOD_SANITIZE)
    target_compile_definitions(install_tests PRIVATE HEXAPOD_PACKAGE_TEST=1)
  endif()
  target_include_directories(install_tests PRIVATE ${PROJECT_SOURCE_DIR}/tests/integration)
endif()
