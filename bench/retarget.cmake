# Issue 26 end to end (a program, not a test): the retarget latency, the merge window's
# cost to a lone write and a grouped write against one MoveTo, hexapodd as a process
# on its simulator and on galil-sim (docs/performance.md, "Per-axis writes").
if(TARGET hexapodd AND TARGET galil-sim AND TARGET hexapod_test_process)
  add_executable(retarget_bench ${CMAKE_CURRENT_LIST_DIR}/retarget_bench.cpp)
  target_link_libraries(retarget_bench PRIVATE hexapod_test_process CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
  set_target_properties(retarget_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_dependencies(retarget_bench hexapodd galil-sim)
endif()
