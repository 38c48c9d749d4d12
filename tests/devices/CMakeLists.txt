hexapod_add_test(devices_tests
  SOURCES property_store_test.cpp hexapod_device_test.cpp motion_control_test.cpp sim_drive_test.cpp safety_test.cpp schema_test.cpp
    plan_sequencer_test.cpp sim_drive_sequence_test.cpp frames_test.cpp galil_port_cam_test.cpp
    galil_record_stream_test.cpp data_recorder_test.cpp frame_ranges_test.cpp
    supervision_test.cpp stop_path_test.cpp axis_moves_test.cpp per_axis_writes_test.cpp
  LIBS hexapod_devices hexapod_config hexapod_motion)

# The claim on a Galil controller kept in the controller (issue 24, items 1 and 9), over the emulator in process.
hexapod_add_test(galil_claim_tests
  SOURCES galil_claim_test.cpp
  LIBS hexapod_devices hexapod_config hexapod_sim fmt::fmt)

# The device's threads and locks (issue 25, docs/architecture.md "Lock order"). A binary
# of its own: it interposes pthread_cond_clockwait to hold the worker before its wait.
hexapod_add_test(device_threading_tests
  SOURCES device_threading_test.cpp
  LIBS hexapod_devices hexapod_config hexapod_motion ${CMAKE_DL_LIBS})

# The move supervisor alone on the simulator drive turned by hand (issue 25): no device, no thread.
hexapod_add_test(move_supervisor_tests
  SOURCES move_supervisor_test.cpp move_supervisor_retarget_test.cpp
  LIBS hexapod_devices hexapod_config hexapod_motion fmt::fmt)
