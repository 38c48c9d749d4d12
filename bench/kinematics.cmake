# Kinematics benchmarks: IK, IK with Jacobian, FK warm and cold, move validation.
add_executable(kinematics_bench ${CMAKE_CURRENT_LIST_DIR}/kinematics_bench.cpp)
target_link_libraries(kinematics_bench PRIVATE hexapod_kinematics hexapod_config benchmark::benchmark)
target_compile_definitions(kinematics_bench PRIVATE HEXAPOD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(kinematics_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
