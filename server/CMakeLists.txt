# The network front of hexapodd: acceptor, sessions, dispatcher, event hub.
# The hexapodd program and other parts add themselves as server/*.cmake files.
if(NOT TARGET hexapod_protocol)
  include(${PROJECT_SOURCE_DIR}/protocol/codec.cmake)
endif()

find_package(OpenSSL REQUIRED)  # SHA-256 of login tokens, random tokens

add_library(hexapod_server
  src/access.cpp
  src/device_lanes.cpp
  src/device_locks.cpp
  src/dispatcher.cpp
  src/event_hub.cpp
  src/http_front.cpp
  src/instance_lock.cpp
  src/listen.cpp
  src/session.cpp
  src/server.cpp
  src/stats.cpp
  src/tcp_transport.cpp
  src/websocket_transport.cpp)
target_include_directories(hexapod_server PUBLIC include)
target_link_libraries(hexapod_server
  PUBLIC hexapod_protocol hexapod_devices hexapod_asio Boost::boost Threads::Threads
  PRIVATE fmt::fmt spdlog::spdlog OpenSSL::Crypto)
target_compile_definitions(hexapod_server PUBLIC BOOST_ASIO_NO_DEPRECATED)
# The panel's files, embedded (docs/panel.md).
include(${CMAKE_CURRENT_SOURCE_DIR}/http/embed.cmake)

file(GLOB server_parts ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(part ${server_parts})
  include(${part})
endforeach()
