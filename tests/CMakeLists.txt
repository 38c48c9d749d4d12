# Tests mirror the module folders; integration/ starts real processes on loopback.
foreach(module kinematics config motion sim protocol devices server clients tools integration)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
# The install rules, the systemd units and the Debian package (packaging/), after every program.
add_subdirectory(install)
