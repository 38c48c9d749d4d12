add_library(hexapod_devices
  src/device.cpp
  src/drive.cpp
  src/property_store.cpp
  src/estimator.cpp
  src/plan_adapter.cpp
  src/move_supervisor.cpp
  src/sim_drive.cpp
  src/drive_spec.cpp
  src/galil_connection.cpp
  src/galil_drive.cpp
  src/hexapod_device.cpp
  src/stop_code.cpp
  src/plan_sequencer.cpp
  src/galil_controller_port.cpp
  src/sim_controller_port.cpp)
target_include_directories(hexapod_devices PUBLIC include)
target_link_libraries(hexapod_devices
  PUBLIC hexapod_config hexapod_motion hexapod_sim hexapod_protocol_galil nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE spdlog::spdlog fmt::fmt)
