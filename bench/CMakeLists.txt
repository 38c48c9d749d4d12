# Benchmarks are their own targets, never part of the test command.
file(GLOB bench_cmake_parts ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(part ${bench_cmake_parts})
  include(${part})
endforeach()
