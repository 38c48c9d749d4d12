# The device model (device.hpp, error.hpp, registry.hpp and device.cpp): the plain types
# a request or a reply carries (Json, Error, Result, Quality, AttributeInfo...) without the
# drives, the motion planner or the simulator. The protocol library needs only these, so
# the console, which links the protocol, links no motion, sim or Galil code.
add_library(hexapod_device_model src/device.cpp src/device_schema.cpp)
target_include_directories(hexapod_device_model PUBLIC include)
target_link_libraries(hexapod_device_model PUBLIC nlohmann_json::nlohmann_json)

add_library(hexapod_devices
  src/drive.cpp
  src/data_recorder.cpp
  src/property_store.cpp
  src/estimator.cpp
  src/plan_adapter.cpp
  src/move_supervisor.cpp
  src/move_supervisor_start.cpp
  src/move_supervisor_report.cpp
  src/move_checks.cpp
  src/limit_switches.cpp
  src/homing_sequence.cpp
  src/backlash_tracker.cpp
  src/drive_clock.cpp
  src/sim_drive.cpp
  src/drive_spec.cpp
  src/galil_connection.cpp
  src/galil_claim.cpp
  src/galil_record_stream.cpp
  src/galil_drive.cpp
  src/galil_drive_link.cpp
  src/galil_drive_records.cpp
  src/galil_drive_motion.cpp
  src/galil_drive_stop.cpp
  src/galil_drive_triggers.cpp
  src/hexapod_device.cpp
  src/hexapod_schema.cpp
  src/hexapod_schema_state.cpp
  src/hexapod_schema_commands.cpp
  src/device_values.cpp
  src/device_state.cpp
  src/device_readings.cpp
  src/device_lifecycle.cpp
  src/device_settings.cpp
  src/command_args.cpp
  src/set_point.cpp
  src/reachability.cpp
  src/motion_commands.cpp
  src/axis_moves.cpp
  src/published_limits.cpp
  src/motion_recorder.cpp
  src/fly_scan_run.cpp
  src/estimate_worker.cpp
  src/update_notifier.cpp
  src/user_frame_ranges.cpp
  src/stop_code.cpp
  src/plan_sequencer.cpp
  src/galil_controller_port.cpp
  src/galil_trigger_program.cpp
  src/sim_controller_port.cpp
  src/stored_positions.cpp
  src/user_limits.cpp)
target_include_directories(hexapod_devices PUBLIC include)
target_link_libraries(hexapod_devices
  PUBLIC hexapod_device_model hexapod_config hexapod_motion hexapod_sim hexapod_protocol_galil nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE spdlog::spdlog fmt::fmt)
