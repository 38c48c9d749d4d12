add_library(hexapod_devices src/device.cpp)
target_include_directories(hexapod_devices PUBLIC include)
target_link_libraries(hexapod_devices PUBLIC hexapod_config nlohmann_json::nlohmann_json Threads::Threads)
