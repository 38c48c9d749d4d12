# Fault soak (a program, not a test; minutes): hexapodd on galil-sim through hundreds
# of random moves with Stop, Abort, injected leg faults, dropped controller
# connections and daemon restarts by SIGKILL. docs/reliability.md, "Fault soak".
if(TARGET hexapodd AND TARGET galil-sim AND TARGET hexapod_test_process)
  add_executable(soak_bench ${CMAKE_CURRENT_LIST_DIR}/soak_bench.cpp)
  target_link_libraries(soak_bench PRIVATE hexapod_test_process CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
  set_target_properties(soak_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_dependencies(soak_bench hexapodd galil-sim)
endif()
