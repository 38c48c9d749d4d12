# hexapod-token: makes login tokens and keeps the tokens file hexapodd reads
# (SHA-256 hashes only; docs/security.md).
if(TARGET hexapod_server)
  add_executable(hexapod-token ${CMAKE_CURRENT_LIST_DIR}/hexapod_token.cpp)
  target_link_libraries(hexapod-token PRIVATE hexapod_server CLI11::CLI11 fmt::fmt)
  set_target_properties(hexapod-token PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tools)
endif()
