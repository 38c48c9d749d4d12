hexapod_add_test(devices_tests
  SOURCES property_store_test.cpp hexapod_device_test.cpp motion_control_test.cpp sim_drive_test.cpp safety_test.cpp schema_test.cpp
    plan_sequencer_test.cpp sim_drive_sequence_test.cpp frames_test.cpp galil_port_cam_test.cpp
    galil_record_stream_test.cpp data_recorder_test.cpp stop_path_test.cpp
  LIBS hexapod_devices hexapod_config hexapod_motion)
