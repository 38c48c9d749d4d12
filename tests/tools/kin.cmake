# hexapod-kin, run as a process: JSON output against the spec's reference values,
# exit statuses for usage and configuration errors.
hexapod_add_test(hexapod_kin_tool_tests
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/hexapod_kin_test.cpp
  LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(hexapod_kin_tool_tests PRIVATE HEXAPOD_KIN_PATH="$<TARGET_FILE:hexapod-kin>")
add_dependencies(hexapod_kin_tool_tests hexapod-kin)
