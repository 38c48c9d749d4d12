add_executable(hexapodd main.cpp daemon_config.cpp instance_claims.cpp
  check_config.cpp log_sinks.cpp reload.cpp service_notify.cpp)
set_target_properties(hexapodd PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/server)
target_compile_definitions(hexapodd PRIVATE HEXAPOD_DEFAULT_CONFIG="${PROJECT_SOURCE_DIR}/config/hexapodd.json")
target_link_libraries(hexapodd PRIVATE hexapod_server hexapod_devices hexapod_config CLI11::CLI11 spdlog::spdlog fmt::fmt)
target_link_libraries(hexapodd PRIVATE hexapod_tango)  # the Tango front end (server/tango.cmake)
# sd_notify(3) for systemd's Type=notify (service_notify.cpp).
find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
target_link_libraries(hexapodd PRIVATE PkgConfig::SYSTEMD)
