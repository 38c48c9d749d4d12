# The stepper plant, the DMC-4080 controller model (with its cam table and PVT buffers),
# its command interpreter (with its expressions, handles and program threads; the
# command set one file per family) and the galil-sim TCP server (with its control port).
add_library(hexapod_sim
  src/plant.cpp
  src/cam_memory.cpp
  src/pvt_buffer.cpp
  src/controller.cpp
  src/controller_motion.cpp
  src/controller_cam.cpp
  src/pacing.cpp
  src/galil_expression.cpp
  src/galil_handles.cpp
  src/galil_program.cpp
  src/galil_emulator.cpp
  src/galil_variables.cpp
  src/galil_message.cpp
  src/galil_axis_commands.cpp
  src/galil_ecam_commands.cpp
  src/galil_commands.cpp)
target_include_directories(hexapod_sim PUBLIC include)
target_link_libraries(hexapod_sim PUBLIC hexapod_config hexapod_kinematics hexapod_protocol_galil PRIVATE fmt::fmt)

add_library(hexapod_galil_server src/galil_server.cpp src/galil_control.cpp)
target_link_libraries(hexapod_galil_server PUBLIC hexapod_sim hexapod_asio Boost::headers Threads::Threads PRIVATE fmt::fmt)

add_executable(galil-sim src/galil_sim_main.cpp)
target_link_libraries(galil-sim PRIVATE hexapod_galil_server CLI11::CLI11 fmt::fmt)
# As hexapodd's: the source tree's M3, so that galil-sim starts from any working directory.
target_compile_definitions(galil-sim PRIVATE HEXAPOD_DEFAULT_HEXAPOD_CONFIG="${PROJECT_SOURCE_DIR}/config/m3.json")
