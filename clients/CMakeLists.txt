# The clients of hexapodd: the console (people), the scan client (scans from the
# command line or a JSON file) and, in python/, a pure-Python client package.
# What the programs share: the JSON-lines connection, the console's bridge to the
# daemon's text console, scan definitions and data files.
add_library(hexapod_clients
  src/connection.cpp
  src/credentials.cpp
  src/text_bridge.cpp
  src/scan_plan.cpp
  src/scan_writer.cpp)
target_include_directories(hexapod_clients PUBLIC include)
target_link_libraries(hexapod_clients PUBLIC hexapod_protocol nlohmann_json::nlohmann_json PRIVATE fmt::fmt)

find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBEDIT REQUIRED IMPORTED_TARGET libedit)

add_executable(hexapod-console console/main.cpp console/line_editor.cpp)
target_link_libraries(hexapod-console PRIVATE hexapod_clients hexapod_protocol PkgConfig::LIBEDIT CLI11::CLI11 fmt::fmt)
set_target_properties(hexapod-console PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/clients)

add_executable(hexapod-scan scan/main.cpp)
target_link_libraries(hexapod-scan PRIVATE hexapod_clients CLI11::CLI11 fmt::fmt)
set_target_properties(hexapod-scan PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/clients)
