add_library(hexapod_devices
  src/device.cpp
  src/drive.cpp
  src/property_store.cpp
  src/estimator.cpp
  src/plan_adapter.cpp
  src/move_supervisor.cpp
  src/hexapod_device.cpp)
target_include_directories(hexapod_devices PUBLIC include)
target_link_libraries(hexapod_devices
  PUBLIC hexapod_config hexapod_motion nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE spdlog::spdlog fmt::fmt)
