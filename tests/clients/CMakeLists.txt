# The clients against real hexapodd processes on loopback (and their scan and
# data-file code on its own). The Python client's unittest suite runs here too.
if(NOT TARGET hexapod_clients)
  return()
endif()

hexapod_add_test(clients_scan_plan_tests
  SOURCES scan_plan_test.cpp client_support.cpp
  LIBS hexapod_clients hexapod_test_process util
  LABELS clients)

if(TARGET hexapodd)
  hexapod_add_test(clients_console_tests
    SOURCES console_test.cpp client_support.cpp
    LIBS hexapod_test_process nlohmann_json::nlohmann_json util
    LABELS clients integration)
  add_dependencies(clients_console_tests hexapodd hexapod-console)

  hexapod_add_test(clients_scan_tests
    SOURCES scan_test.cpp client_support.cpp
    LIBS hexapod_test_process hexapod_kinematics hexapod_config nlohmann_json::nlohmann_json util
    LABELS clients integration)
  add_dependencies(clients_scan_tests hexapodd hexapod-scan)

  find_package(Python3 3.11 COMPONENTS Interpreter)
  if(Python3_Interpreter_FOUND)
    add_test(NAME clients_python_unittest
      COMMAND ${Python3_EXECUTABLE} -m unittest discover -s ${PROJECT_SOURCE_DIR}/clients/python/tests -v)
    set_tests_properties(clients_python_unittest PROPERTIES
      ENVIRONMENT "HEXAPODD=$<TARGET_FILE:hexapodd>;HEXAPOD_CONFIG=${PROJECT_SOURCE_DIR}/config/hexapodd.json;PYTHONPATH=${PROJECT_SOURCE_DIR}/clients/python;PYTHONDONTWRITEBYTECODE=1"
      TIMEOUT 300
      LABELS "clients;integration")
  endif()
endif()
