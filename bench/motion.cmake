# Motion planning benchmarks: plan_move on the thesis' moves (ECAM and PVT), a 4 mm
# move with a full 256-segment table and its dense forward-kinematics verification,
# and the sampling a simulator does while executing a plan.
add_executable(motion_bench ${CMAKE_CURRENT_LIST_DIR}/motion_bench.cpp)
target_link_libraries(motion_bench PRIVATE hexapod_motion hexapod_config benchmark::benchmark)
target_compile_definitions(motion_bench PRIVATE HEXAPOD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(motion_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
