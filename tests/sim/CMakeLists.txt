# (recreated by the lead after an accidental deletion: every *_test.cpp here is part of sim_tests)
file(GLOB sim_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
hexapod_add_test(sim_tests
  SOURCES ${sim_test_sources}
  LIBS hexapod_sim hexapod_config)
