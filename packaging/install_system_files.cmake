# Runs when installing (cmake --install, CPack): puts the configuration, the state
# directory and the systemd units where the prefix in use says (packaging/CMakeLists.txt).
if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
  set(etc_dir /etc)
  set(var_dir /var)
  set(unit_dir /lib/systemd/system)
else()
  set(etc_dir ${CMAKE_INSTALL_PREFIX}/etc)
  set(var_dir ${CMAKE_INSTALL_PREFIX}/var)
  set(unit_dir ${CMAKE_INSTALL_PREFIX}/lib/systemd/system)
endif()
# file(INSTALL) puts DESTDIR in front of an absolute destination itself; MAKE_DIRECTORY does not.
set(destdir "$ENV{DESTDIR}")

file(INSTALL ${HEXAPOD_SOURCE_DIR}/config/hexapodd.json ${HEXAPOD_SOURCE_DIR}/config/m3.json
             ${HEXAPOD_SOURCE_DIR}/config/galil-m3.json
     DESTINATION "${etc_dir}/hexapodd" FILE_PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
file(MAKE_DIRECTORY "${destdir}${var_dir}/lib/hexapodd")

file(READ ${HEXAPOD_PACKAGING_DIR}/systemd/common.conf common)
string(STRIP "${common}" common)
foreach(unit hexapodd.service hexapodd@.service)
  file(READ ${HEXAPOD_PACKAGING_DIR}/systemd/${unit}.in text)
  string(REPLACE "@HEXAPOD_UNIT_COMMON@" "${common}" text "${text}")
  string(REPLACE "@HEXAPOD_SBIN_DIR@" "${CMAKE_INSTALL_PREFIX}/${HEXAPOD_SBIN_REL}" text "${text}")
  string(REPLACE "@HEXAPOD_DOC_DIR@" "${CMAKE_INSTALL_PREFIX}/${HEXAPOD_DOC_REL}" text "${text}")
  string(REPLACE "@HEXAPOD_ETC_DIR@" "${etc_dir}/hexapodd" text "${text}")
  file(WRITE ${HEXAPOD_STAGING_DIR}/${unit} "${text}")
  file(INSTALL ${HEXAPOD_STAGING_DIR}/${unit} DESTINATION "${unit_dir}"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
endforeach()
