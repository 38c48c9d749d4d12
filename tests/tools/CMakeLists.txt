# Tests of the command-line tools, run as processes. Each tool's tests live in their
# own <tool>.cmake here (kin.cmake: hexapod-kin), so tools are added without touching
# this file.
file(GLOB tool_test_parts ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(part ${tool_test_parts})
  include(${part})
endforeach()
