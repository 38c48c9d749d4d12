# hexapodd under load (a program, not a test): 64 readers, 16 subscribers at 1 kHz
# during moves, without and with a client that never reads; latency, events,
# drops and the daemon's memory (docs/reliability.md, "Load").
if(TARGET hexapodd AND TARGET hexapod_test_process)
  add_executable(load_bench ${CMAKE_CURRENT_LIST_DIR}/load_bench.cpp)
  target_link_libraries(load_bench PRIVATE hexapod_test_process CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
  set_target_properties(load_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_dependencies(load_bench hexapodd)
endif()
