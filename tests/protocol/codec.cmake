# The JSON-lines codec and the text console.
hexapod_add_test(protocol_codec_tests
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/json_codec_test.cpp ${CMAKE_CURRENT_LIST_DIR}/text_console_test.cpp
    ${CMAKE_CURRENT_LIST_DIR}/ops_test.cpp ${CMAKE_CURRENT_LIST_DIR}/json_shortcut_test.cpp
  LIBS hexapod_protocol fmt::fmt)
