# The Tango front end of hexapodd (server/tango/, docs/tango.md): cppTango 9.3 from
# Debian's libtango-dev, found through pkg-config only. Linked into hexapodd alone
# (it defines Tango::DServer::class_factory, which every Tango server defines once).
find_package(PkgConfig REQUIRED)
pkg_check_modules(TANGO REQUIRED IMPORTED_TARGET tango)

# One file per concept (docs/tango.md, "The Tango front end's rooms"); the headers
# beside them in src/ are private (they include Tango's).
set(HEXAPOD_TANGO_SOURCES front_end.cpp context.cpp tango_types.cpp lock_mirror.cpp event_pusher.cpp
  tango_device.cpp attribute_adapter.cpp command_adapter.cpp admin_commands.cpp tango_class.cpp)
list(TRANSFORM HEXAPOD_TANGO_SOURCES PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/tango/src/)
add_library(hexapod_tango ${HEXAPOD_TANGO_SOURCES})
target_include_directories(hexapod_tango PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tango/include)
target_link_libraries(hexapod_tango
  PUBLIC hexapod_server hexapod_device_model
  PRIVATE PkgConfig::TANGO fmt::fmt spdlog::spdlog Threads::Threads)
# Tango's AutoTangoMonitor warns -Wmaybe-uninitialized at -O2 inside its own header;
# silenced for this target's translation units only.
target_compile_options(hexapod_tango PRIVATE -Wno-maybe-uninitialized)
# One unity batch for all of them: <tango.h> costs most of a translation unit's time
# (~8 s of CPU): in two batches the target took 20.4 s of CPU, in one 13.6 s (the one
# front_end.cpp before the split: 13.4 s).
set_target_properties(hexapod_tango PROPERTIES UNITY_BUILD_BATCH_SIZE 0)
