add_library(hexapod_motion
  src/profile.cpp src/path.cpp src/scaling.cpp src/planner.cpp src/ecam_fit.cpp src/pvt.cpp src/move_plan.cpp src/fly_scan.cpp
  src/trajectory.cpp src/knot_velocities.cpp)
target_include_directories(hexapod_motion PUBLIC include)
target_link_libraries(hexapod_motion PUBLIC hexapod_kinematics hexapod_config PRIVATE fmt::fmt)
