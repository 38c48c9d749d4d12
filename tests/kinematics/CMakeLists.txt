hexapod_add_test(kinematics_tests
  SOURCES inverse_test.cpp round_trip_test.cpp jacobian_test.cpp forward_test.cpp workspace_test.cpp frames_test.cpp
          fast_path_test.cpp ${PROJECT_SOURCE_DIR}/bench/peers/genhexkins_peer.cpp
  LIBS hexapod_kinematics hexapod_config)
# fast_path_test checks the internal leg evaluation (kinematics/src) and compares with
# the genhexkins transcription that the kinematics benchmark runs (bench/peers).
target_include_directories(kinematics_tests PRIVATE ${PROJECT_SOURCE_DIR}/kinematics/src ${PROJECT_SOURCE_DIR}/bench)
