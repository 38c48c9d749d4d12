# The network front: codecs, loopback round trips under load, event latency.
add_executable(server_bench ${CMAKE_CURRENT_LIST_DIR}/server_bench.cpp)
target_include_directories(server_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests/server)
target_link_libraries(server_bench PRIVATE hexapod_server benchmark::benchmark fmt::fmt Threads::Threads)
set_target_properties(server_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
