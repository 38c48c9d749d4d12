# hexapod-plan, run as a process: JSON fields against the spec's lower bounds, the
# tables, refusals and usage errors with exit status 2.
hexapod_add_test(hexapod_plan_tool_tests
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/hexapod_plan_test.cpp
  LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(hexapod_plan_tool_tests PRIVATE HEXAPOD_PLAN_PATH="$<TARGET_FILE:hexapod-plan>")
add_dependencies(hexapod_plan_tool_tests hexapod-plan)
