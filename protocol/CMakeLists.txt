# The protocol module. Each codec keeps its own .cmake part so that engineers can
# add theirs without touching another's.
include(${CMAKE_CURRENT_SOURCE_DIR}/galil.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/codec.cmake)
