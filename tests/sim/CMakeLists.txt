hexapod_add_test(sim_tests
  SOURCES plant_test.cpp controller_test.cpp emulator_test.cpp ecam_documented_test.cpp galil_documented_test.cpp galil_program_test.cpp thesis_program_test.cpp
  LIBS hexapod_sim hexapod_config fmt::fmt)

# The pieces of the controller and the interpreter on their own: the cam table, the PVT
# buffer, expressions, the mnemonic table, the handles with their output and DR schedule,
# and the program threads (with a recording host instead of the command set).
hexapod_add_test(sim_parts_tests
  SOURCES cam_memory_test.cpp pvt_buffer_test.cpp galil_expression_test.cpp galil_mnemonics_test.cpp
          galil_handles_test.cpp galil_program_threads_test.cpp
  LIBS hexapod_sim)

# The control port's commands, on the emulator without TCP.
hexapod_add_test(galil_control_tests
  SOURCES galil_control_test.cpp
  LIBS hexapod_galil_server hexapod_config fmt::fmt)

# Starts galil-sim as a process on an ephemeral loopback port.
hexapod_add_test(galil_sim_process_tests
  SOURCES galil_sim_process_test.cpp
  LIBS hexapod_protocol_galil)
add_dependencies(galil_sim_process_tests galil-sim)
