# Each protocol codec registers its tests in its own .cmake part.
file(GLOB protocol_test_parts ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(part ${protocol_test_parts})
  include(${part})
endforeach()
