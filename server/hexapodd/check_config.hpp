#pragma once
// hexapodd --check-config FILE: the checks the daemon makes before it starts (every
// field of the configuration and the hexapod files it names, the drives, the bind
// address against the access rules, the rules and the tokens file), and nothing
// else: no port is bound, no lock taken, no drive connected. For use before a
// restart (`sudo -u hexapod hexapodd --check-config /etc/hexapodd/hexapodd.json`:
// the tokens file must belong to the user that runs the check, as to the daemon's).
#include <iosfwd>
#include <string>

namespace hexapod::daemon {

struct CheckConfigOverrides {
  std::string bind;          // --bind; empty: the configuration's
  std::string drive_option;  // --drive; empty: each device's own
};

// Prints "FILE: OK: ..." (a summary) to `out` and returns 0, or "FILE: ERROR..."
// (the first problem, named) to `err` and returns 1.
int check_config(const std::string& file, const std::string& state_dir, const CheckConfigOverrides& overrides,
                 std::ostream& out, std::ostream& err);

}  // namespace hexapod::daemon
