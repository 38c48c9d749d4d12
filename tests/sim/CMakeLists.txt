hexapod_add_test(sim_tests
  SOURCES plant_test.cpp controller_test.cpp emulator_test.cpp
  LIBS hexapod_sim hexapod_config fmt::fmt)
