# The Tango front end of hexapodd (server/tango/, docs/tango.md): cppTango 9.3 from
# Debian's libtango-dev, found through pkg-config only. Linked into hexapodd alone
# (it defines Tango::DServer::class_factory, which every Tango server defines once).
find_package(PkgConfig REQUIRED)
pkg_check_modules(TANGO REQUIRED IMPORTED_TARGET tango)

add_library(hexapod_tango ${CMAKE_CURRENT_SOURCE_DIR}/tango/src/front_end.cpp)
target_include_directories(hexapod_tango PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tango/include)
target_link_libraries(hexapod_tango
  PUBLIC hexapod_server hexapod_device_model
  PRIVATE PkgConfig::TANGO fmt::fmt spdlog::spdlog Threads::Threads)
# Tango's AutoTangoMonitor warns -Wmaybe-uninitialized at -O2 inside its own header;
# silenced for this target's translation units only.
target_compile_options(hexapod_tango PRIVATE -Wno-maybe-uninitialized)
