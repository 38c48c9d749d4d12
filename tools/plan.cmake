# hexapod-plan: plan a straight-line move from the command line and print it as JSON.
# Without --config it reads this source tree's config/m3.json.
add_executable(hexapod-plan ${CMAKE_CURRENT_LIST_DIR}/hexapod_plan.cpp)
target_link_libraries(hexapod-plan PRIVATE hexapod_motion hexapod_config CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(hexapod-plan PRIVATE HEXAPOD_DEFAULT_CONFIG="${PROJECT_SOURCE_DIR}/config/m3.json")
set_target_properties(hexapod-plan PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tools)
