# The thesis' own DMC kinematics (sim/dmc/thesis_kinematics.dmc) on galil-sim's
# interpreter, timed in controller time, beside hexapodd's IK and FK in one run.
add_executable(thesis_bench ${CMAKE_CURRENT_LIST_DIR}/thesis_bench.cpp)
target_link_libraries(thesis_bench PRIVATE hexapod_sim hexapod_kinematics hexapod_config benchmark::benchmark fmt::fmt)
target_compile_definitions(thesis_bench PRIVATE HEXAPOD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_target_properties(thesis_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
