# The Tango front end through real Tango clients: PyTango (and Taurus) from Debian, so
# /usr/bin/python3, never the first python3 on PATH. Registered in the release build
# only: they test the protocol against the daemon, and the sanitizer build's daemon is
# the same code (docs/tango.md, Tests, says what ASAN says of omniORB and cppTango).
if(NOT HEXAPOD_SANITIZE)
  foreach(suite tango_nodb tango_frames tango_db taurus tango_startup tango_axes)
    hexapod_add_daemon_pytest(server_${suite}_pytest ${CMAKE_CURRENT_SOURCE_DIR}/test_${suite}.py
      ENV "QT_QPA_PLATFORM=offscreen" LABELS server tango integration)
  endforeach()
endif()
