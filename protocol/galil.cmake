# Galil DMC reply framing, error codes and the binary data record (QR/DR).
# Shared by the emulator (sim/) and the daemon's Galil client.
add_library(hexapod_protocol_galil
  ${CMAKE_CURRENT_LIST_DIR}/src/galil_errors.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/galil_record.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/galil_reply.cpp)
target_include_directories(hexapod_protocol_galil PUBLIC ${CMAKE_CURRENT_LIST_DIR}/include)
target_link_libraries(hexapod_protocol_galil PRIVATE fmt::fmt)
