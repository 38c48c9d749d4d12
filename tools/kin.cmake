# hexapod-kin: inverse and forward kinematics of a hexapod configuration from the
# command line. Without --config it reads this source tree's config/m3.json.
add_executable(hexapod-kin ${CMAKE_CURRENT_LIST_DIR}/hexapod_kin.cpp)
target_link_libraries(hexapod-kin PRIVATE hexapod_config hexapod_kinematics CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(hexapod-kin PRIVATE HEXAPOD_DEFAULT_CONFIG="${PROJECT_SOURCE_DIR}/config/m3.json")
set_target_properties(hexapod-kin PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tools)
