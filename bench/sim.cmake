# Simulator benchmarks: a servo sample of the controller model with six legs moving
# (independent and ECAM), the plant's true pose, and the emulator's command and
# data-record round trips (what bounds galil-sim's reply latency).
add_executable(sim_bench ${CMAKE_CURRENT_LIST_DIR}/sim_bench.cpp)
target_link_libraries(sim_bench PRIVATE hexapod_sim hexapod_config benchmark::benchmark)
target_compile_definitions(sim_bench PRIVATE HEXAPOD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(sim_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
