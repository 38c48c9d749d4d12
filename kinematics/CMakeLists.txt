add_library(hexapod_kinematics
  src/pose.cpp src/geometry.cpp src/inverse.cpp src/jacobian.cpp src/forward.cpp src/workspace.cpp src/frames.cpp)
target_include_directories(hexapod_kinematics PUBLIC include)
target_link_libraries(hexapod_kinematics PUBLIC Eigen3::Eigen PRIVATE fmt::fmt)
# Nothing here reads errno, and with it set by sqrt GCC wraps every leg's square root
# in a check and a call to libm, which stops it unrolling and scheduling the six legs.
# Results are unchanged (sqrt is correctly rounded either way).
target_compile_options(hexapod_kinematics PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-fno-math-errno>)
