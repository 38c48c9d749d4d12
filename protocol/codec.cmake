# The client protocol: requests, the JSON-lines codec and the text console (no sockets).
add_library(hexapod_protocol
  ${CMAKE_CURRENT_LIST_DIR}/src/ops.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/request.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/json_codec.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/json_request_shortcut.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/text_console.cpp)
target_include_directories(hexapod_protocol PUBLIC ${CMAKE_CURRENT_LIST_DIR}/include)
target_link_libraries(hexapod_protocol PUBLIC hexapod_device_model nlohmann_json::nlohmann_json PRIVATE fmt::fmt)
