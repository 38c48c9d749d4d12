# The request path against Redis (a program, not a test): hexapodd's JSON read and ping
# against redis-server's GET and PING, both started as child processes, one client,
# one run. Needs Debian's redis-server at run time (docs/performance.md).
if(TARGET hexapodd AND TARGET hexapod_test_process)
  add_executable(request_path_bench ${CMAKE_CURRENT_LIST_DIR}/request_path_bench.cpp)
  target_link_libraries(request_path_bench PRIVATE hexapod_test_process CLI11::CLI11 nlohmann_json::nlohmann_json Threads::Threads)
  set_target_properties(request_path_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  add_dependencies(request_path_bench hexapodd)
endif()
