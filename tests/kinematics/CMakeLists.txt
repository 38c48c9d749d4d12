hexapod_add_test(kinematics_tests
  SOURCES inverse_test.cpp
  LIBS hexapod_kinematics hexapod_config)
