hexapod_add_test(config_tests
  SOURCES hexapod_config_test.cpp
  LIBS hexapod_config hexapod_kinematics)
