# The stepper plant, the DMC-4080 controller model, its command interpreter and the
# galil-sim TCP server.
add_library(hexapod_sim src/plant.cpp src/controller.cpp src/pacing.cpp)
target_include_directories(hexapod_sim PUBLIC include)
target_link_libraries(hexapod_sim PUBLIC hexapod_config hexapod_kinematics hexapod_protocol_galil)
