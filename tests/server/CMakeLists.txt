# The server over real loopback sockets, against a fake device.
hexapod_add_test(server_tests
  SOURCES server_test.cpp events_test.cpp limits_test.cpp dispatcher_test.cpp access_test.cpp wait_test.cpp
    instance_lock_test.cpp http_test.cpp read_at_once_test.cpp
  LIBS hexapod_server spdlog::spdlog
  TIMEOUT 120)

# Reloading the access rules and tokens (SIGHUP in hexapodd).
hexapod_add_test(server_reload_tests
  SOURCES reload_test.cpp
  LIBS hexapod_server spdlog::spdlog
  TIMEOUT 60)
# hexapod_add_daemon_pytest(NAME FILE [LABELS ...] [ENV ...]): a pytest file run by
# Debian's /usr/bin/python3 (its python3-pytest and the packages the file imports)
# against the built hexapodd, which it finds with the repository through the
# environment. The callers register theirs in the release build only.
set(HEXAPOD_SYSTEM_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with Debian's python3-pytest, python3-tango, python3-selenium...")
function(hexapod_add_daemon_pytest name file)
  cmake_parse_arguments(ARG "" "" "LABELS;ENV" ${ARGN})
  add_test(NAME ${name}
    COMMAND ${HEXAPOD_SYSTEM_PYTHON} -m pytest -q -p no:cacheprovider -W ignore::DeprecationWarning ${file})
  set(env "HEXAPODD=$<TARGET_FILE:hexapodd>" "HEXAPOD_CONFIG=${PROJECT_SOURCE_DIR}/config/hexapodd.json"
    "HEXAPOD_SOURCE_DIR=${PROJECT_SOURCE_DIR}" "HEXAPOD_BINARY_DIR=${PROJECT_BINARY_DIR}" "PYTHONDONTWRITEBYTECODE=1"
    ${ARG_ENV})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "${env}" TIMEOUT 300 LABELS "${ARG_LABELS}")
endfunction()

add_subdirectory(tango)  # the Tango front end, through PyTango
add_subdirectory(http)   # the web panel in a real headless Chromium, the WebSocket through python3-websocket
