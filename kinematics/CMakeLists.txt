add_library(hexapod_kinematics
  src/pose.cpp src/geometry.cpp src/inverse.cpp src/jacobian.cpp src/forward.cpp src/workspace.cpp)
target_include_directories(hexapod_kinematics PUBLIC include)
target_link_libraries(hexapod_kinematics PUBLIC Eigen3::Eigen PRIVATE fmt::fmt)
