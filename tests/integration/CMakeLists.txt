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

# A dropped, frozen or reconnecting controller link during a move (issue 24, items 3-5).
if(TARGET hexapodd AND TARGET galil-sim)
  hexapod_add_test(galil_link_tests
    SOURCES galil_link_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json fmt::fmt
    LABELS integration)
  add_dependencies(galil_link_tests hexapodd galil-sim)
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

# Issue 24 items 15, 17, 18: the console's save, replies in the user frame, the recorder and the lock.
if(TARGET hexapodd)
  hexapod_add_test(frames_positions_lock_tests
    SOURCES frames_positions_lock_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(frames_positions_lock_tests hexapodd)
endif()

# Issue 24, items 6, 8 and 13 on galil-sim: supervision at 1 Hz, leg errors after a
# Stop, a fly scan whose link drops (hexapod-scan writes the triggers fired).
if(TARGET hexapodd AND TARGET galil-sim AND TARGET hexapod-scan)
  hexapod_add_test(galil_supervision_tests
    SOURCES galil_supervision_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(galil_supervision_tests hexapodd galil-sim hexapod-scan)
endif()

# What the text console answers a person (issue 24): Stop and Abort at rest, the line
# that ends a watch, a stored position in other frames, numbers without float noise.
if(TARGET hexapodd)
  hexapod_add_test(console_replies_tests
    SOURCES console_replies_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(console_replies_tests hexapodd)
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

# The stop lane over the real protocol (issue 25): a frozen controller's Stop and Abort
# do not wait behind moves waiting after Init, nor does another device's read.
if(TARGET hexapodd AND TARGET galil-sim)
  hexapod_add_test(stop_lane_tests
    SOURCES stop_lane_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(stop_lane_tests hexapodd galil-sim)
endif()

# Per-axis motor clients (issue 26): grouped writes, retargets, defer, per-axis
# qualities, writes that change nothing, limits that follow the pose; on the built-in
# simulator and on galil-sim, judged by the plant's truth and the recorder.
if(TARGET hexapodd AND TARGET galil-sim)
  hexapod_add_test(per_axis_writes_tests
    SOURCES per_axis_writes_test.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json
    LABELS integration)
  add_dependencies(per_axis_writes_tests hexapodd galil-sim)
endif()
