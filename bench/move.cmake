# The end-to-end move benchmark (a program, not Google Benchmark): the thesis' move
# classes on the simulator or a Galil controller, for docs/performance.md.
add_executable(move_bench ${CMAKE_CURRENT_LIST_DIR}/move_bench.cpp)
target_link_libraries(move_bench PRIVATE hexapod_devices CLI11::CLI11 spdlog::spdlog fmt::fmt)
target_compile_definitions(move_bench PRIVATE HEXAPOD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(move_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
