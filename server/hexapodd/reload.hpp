#pragma once
// Reloading who may connect and the login tokens without a restart (SIGHUP in
// hexapodd; the Tango front end calls the same function). The configuration file is
// read again whole and checked as at start; only its server.access section (rules,
// tokens file) is applied, and the tokens file is read again. Every connection, lock
// and move goes on: open connections keep the role they have, new connections and
// logins get the new rules. A file that does not pass is refused and the rules in
// force stay. Other changes in the file (devices, port, limits) need a restart; the
// reload says so when it sees one of them.
#include <filesystem>
#include <string>

#include "hexapod/devices/error.hpp"
#include "hexapod/server/access.hpp"
#include "hexapod/server/server.hpp"

namespace hexapod::daemon {

struct AccessSource {
  std::filesystem::path config_file;   // --config
  std::filesystem::path state_dir;     // --state-dir (where properties files go)
  server::AccessOptions in_force;      // what the server was started with, then each applied reload
  server::ServerOptions started_with;  // the server options at start (to say what a reload does not apply)
};

// On success: what changed ("tokens: +bob (operator), -alice; rules unchanged"), and
// `source.in_force` is the new access. On a refusal: why; nothing changed. Logs
// either way. Thread-safe against the server; one reload at a time per `source`.
dev::Result<std::string> reload_access(AccessSource& source, server::Server& server);

}  // namespace hexapod::daemon
