# Command-line tools; each tool has its own <name>.cmake here.
file(GLOB tool_parts ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(part ${tool_parts})
  include(${part})
endforeach()
