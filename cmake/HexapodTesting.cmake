# hexapod_add_test(NAME SOURCES src... LIBS lib...)
# One GoogleTest executable registered in CTest test by test. Tests find the
# repository's files (config/m3.json) and the built programs through the two
# definitions below, so they run from any working directory.
# The tests' own code is compiled at -Og in the release build: it is test code, and
# -Og compiles it in two thirds of the time of -O2 (docs/performance.md, "Build time").
# The code under test, the libraries and programs, stays at -O2.
set(HEXAPOD_TEST_COMPILE_OPTIONS $<$<CONFIG:Release>:-Og>)
function(hexapod_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gmock GTest::gtest_main Threads::Threads)
  target_compile_options(${name} PRIVATE ${HEXAPOD_TEST_COMPILE_OPTIONS})
  target_compile_definitions(${name} PRIVATE
    HEXAPOD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    HEXAPOD_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name}
    DISCOVERY_TIMEOUT 60
    PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}")
endfunction()
