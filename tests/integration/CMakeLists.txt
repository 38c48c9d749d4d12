add_library(hexapod_test_process STATIC process.cpp)
target_compile_definitions(hexapod_test_process PUBLIC
  HEXAPOD_SOURCE_DIR="${PROJECT_SOURCE_DIR}" HEXAPOD_BINARY_DIR="${PROJECT_BINARY_DIR}")

if(TARGET hexapodd)
  hexapod_add_test(daemon_tests
    SOURCES daemon_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(daemon_tests hexapodd)
  if(TARGET hexapod-token)
    add_dependencies(daemon_tests hexapod-token)
  endif()
endif()

if(TARGET hexapodd)
  hexapod_add_test(fly_scan_tests
    SOURCES fly_scan_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(fly_scan_tests hexapodd)
endif()

if(TARGET hexapodd AND TARGET galil-sim)
  hexapod_add_test(galil_tests
    SOURCES galil_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(galil_tests hexapodd galil-sim)
endif()

if(TARGET hexapodd AND TARGET galil-sim)
  hexapod_add_test(hostile_input_tests
    SOURCES hostile_input_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json fmt::fmt
    LABELS integration)
  add_dependencies(hostile_input_tests hexapodd galil-sim)
endif()

# Fly-scan trigger pulses: the Galil drive in process on a galil-sim process (issue 18).
if(TARGET galil-sim)
  hexapod_add_test(galil_trigger_tests
    SOURCES galil_trigger_test.cpp
    LIBS hexapod_test_process hexapod_devices hexapod_config hexapod_motion
    LABELS integration)
  add_dependencies(galil_trigger_tests galil-sim)
endif()

# The safety issue's items 3 and 4: a second daemon disturbs nothing; a Stop is always served.
if(TARGET hexapodd AND TARGET galil-sim)
  hexapod_add_test(second_instance_tests
    SOURCES second_instance_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json fmt::fmt
    LABELS integration)
  add_dependencies(second_instance_tests hexapodd galil-sim)
endif()

if(TARGET hexapodd)
  hexapod_add_test(stop_always_served_tests
    SOURCES stop_always_served_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(stop_always_served_tests hexapodd)
endif()

# hexapodd as a systemd service: readiness, SIGHUP reload, journald lines, log rotation, --check-config.
if(TARGET hexapodd AND TARGET hexapod-token)
  hexapod_add_test(service_tests
    SOURCES service_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(service_tests hexapodd hexapod-token)
endif()

# Where device calls run (issue 24, items 2 and 7): a frozen controller delays no other
# device's Stop; a move sent before a Stop never begins after it.
if(TARGET hexapodd AND TARGET galil-sim)
  hexapod_add_test(device_lanes_tests
    SOURCES device_lanes_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(device_lanes_tests hexapodd galil-sim)
endif()
