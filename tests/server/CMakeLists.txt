# The server over real loopback sockets, against a fake device.
hexapod_add_test(server_tests
  SOURCES server_test.cpp events_test.cpp limits_test.cpp dispatcher_test.cpp access_test.cpp wait_test.cpp
    instance_lock_test.cpp
  LIBS hexapod_server spdlog::spdlog
  TIMEOUT 120)

# Reloading the access rules and tokens (SIGHUP in hexapodd).
hexapod_add_test(server_reload_tests
  SOURCES reload_test.cpp
  LIBS hexapod_server spdlog::spdlog
  TIMEOUT 60)
add_subdirectory(tango)  # the Tango front end, through PyTango
