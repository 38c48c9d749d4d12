# hexapodd end to end (a program, not a test): estimate rate, event latency and
# request latency under concurrent clients, against the daemon as a process.
if(TARGET hexapodd AND TARGET hexapod_test_process)
  add_executable(daemon_bench ${CMAKE_CURRENT_LIST_DIR}/daemon_bench.cpp)
  target_link_libraries(daemon_bench PRIVATE hexapod_test_process hexapod_device_model CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
  set_target_properties(daemon_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_dependencies(daemon_bench hexapodd)
endif()
