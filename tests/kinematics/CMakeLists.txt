hexapod_add_test(kinematics_tests
  SOURCES inverse_test.cpp round_trip_test.cpp jacobian_test.cpp forward_test.cpp workspace_test.cpp
  LIBS hexapod_kinematics hexapod_config)
