hexapod_add_test(galil_protocol_tests
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/galil_reply_test.cpp ${CMAKE_CURRENT_LIST_DIR}/galil_record_test.cpp
  LIBS hexapod_protocol_galil)
