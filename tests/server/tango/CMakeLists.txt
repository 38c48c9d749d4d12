# The Tango front end through real Tango clients: PyTango (and Taurus) from Debian, so
# /usr/bin/python3, never the first python3 on PATH. Registered in the release build
# only: they test the protocol against the daemon, and the sanitizer build's daemon is
# the same code (docs/tango.md, Tests, says what ASAN says of omniORB and cppTango).
set(HEXAPOD_SYSTEM_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with Debian's python3-tango, python3-pytest, python3-taurus")
if(NOT HEXAPOD_SANITIZE)
  set(tango_test_env
    "HEXAPODD=$<TARGET_FILE:hexapodd>"
    "HEXAPOD_CONFIG=${PROJECT_SOURCE_DIR}/config/hexapodd.json"
    "HEXAPOD_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
    "PYTHONDONTWRITEBYTECODE=1"
    "QT_QPA_PLATFORM=offscreen")
  foreach(suite tango_nodb tango_db taurus)
    add_test(NAME server_${suite}_pytest
      COMMAND ${HEXAPOD_SYSTEM_PYTHON} -m pytest -q -p no:cacheprovider -W ignore::DeprecationWarning
        ${CMAKE_CURRENT_SOURCE_DIR}/test_${suite}.py)
    set_tests_properties(server_${suite}_pytest PROPERTIES
      ENVIRONMENT "${tango_test_env}" TIMEOUT 300 LABELS "server;tango;integration")
  endforeach()
endif()
