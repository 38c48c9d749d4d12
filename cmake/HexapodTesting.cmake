# hexapod_add_test(NAME SOURCES src... LIBS lib...)
# One GoogleTest executable registered in CTest test by test. Tests find the
# repository's files (config/m3.json) and the built programs through the two
# definitions below, so they run from any working directory.
function(hexapod_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gmock GTest::gtest_main Threads::Threads)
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
