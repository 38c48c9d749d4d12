#pragma once
// Telling systemd how the service is doing (sd_notify(3)): READY=1 once the port is
// bound and every device has reported its state (Type=notify units start their
// dependants only then), RELOADING=1 around a SIGHUP reload, STOPPING=1 at shutdown,
// and a STATUS= line that `systemctl status` shows. Outside systemd (no NOTIFY_SOCKET)
// every call does nothing.
#include <string>

namespace hexapod::daemon::service {

// Whether NOTIFY_SOCKET is set: the daemon was started by systemd as Type=notify.
bool under_systemd();
// Sends `state` (newline-separated "KEY=value" assignments); false when not under
// systemd or the message could not be sent.
bool notify(const std::string& state);

bool ready(const std::string& status);      // READY=1 and STATUS=
bool reloading(const std::string& status);  // RELOADING=1 (with MONOTONIC_USEC) and STATUS=
bool stopping(const std::string& status);   // STOPPING=1 and STATUS=
bool status(const std::string& status);     // STATUS= only

}  // namespace hexapod::daemon::service
