# Kinematics benchmarks: IK, IK with Jacobian, FK warm and cold, move validation, and
# the same IK and FK by a genhexkins transcription (bench/peers/) on the same inputs.
add_executable(kinematics_bench ${CMAKE_CURRENT_LIST_DIR}/kinematics_bench.cpp
  ${CMAKE_CURRENT_LIST_DIR}/peers/genhexkins_peer.cpp)
target_include_directories(kinematics_bench PRIVATE ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(kinematics_bench PRIVATE hexapod_kinematics hexapod_config benchmark::benchmark)
target_compile_definitions(kinematics_bench PRIVATE HEXAPOD_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The peer in its own translation unit, as genhexkins is compiled apart from its callers,
# with the library's -fno-math-errno (kinematics/CMakeLists.txt), so that the two are
# compiled alike.
set_source_files_properties(${CMAKE_CURRENT_LIST_DIR}/peers/genhexkins_peer.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON
  COMPILE_OPTIONS "$<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno>")
set_target_properties(kinematics_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
