# Every *_test.cpp here is part of motion_tests.
file(GLOB motion_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
hexapod_add_test(motion_tests
  SOURCES ${motion_test_sources}
  LIBS hexapod_motion hexapod_kinematics hexapod_config)
# hexapod::test::m3() lives with the kinematics tests.
target_include_directories(motion_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../kinematics)
