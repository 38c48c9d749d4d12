#pragma once
// hexapodd's Tango front end (cppTango 9.3): one Tango device per device of the
// registry, of one device class whose attributes and commands are generated at
// start-up from each device's AttributeInfo and CommandInfo (docs/tango.md). It
// translates; the devices decide. The lock is the JSON port's (server::DeviceLocks).
//
//   hexapod::tango::block_signals();      // in main(), before any thread starts
//   hexapod::tango::FrontEnd::init(options, names);  // before any drive is opened
//   ... make the devices, the registry, the server ...
//   auto front = hexapod::tango::FrontEnd::start(options, registry, server.locks(), on_shutdown);
//   front.value()->run();                 // until SIGINT/SIGTERM/SIGQUIT (Tango's signal thread)
//
// Tango's headers stay out of this one.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "hexapod/devices/registry.hpp"
#include "hexapod/server/device_locks.hpp"
#include "hexapod/tango/options.hpp"

namespace hexapod::tango {

// Blocks SIGINT, SIGTERM, SIGHUP and SIGQUIT in the calling thread, as Tango::Util::init
// does: called first in main(), every thread started after it inherits the mask, so
// that only Tango's signal thread takes them (and run() lets SIGHUP through to main()).
void block_signals();

// The session id under which Tango clients hold and pass the JSON port's lock.
inline constexpr std::uint64_t kTangoSession = ~std::uint64_t{0};

class FrontEnd {
 public:
  // Tango::Util::init alone, early in main(), before any drive is opened: it connects to
  // the database and exits the process when the instance runs already (cppTango's "This
  // server is already running, exiting!"), and a database that does not answer is an
  // error here (INTERNAL), not after the controllers were touched. start() calls it when
  // main() did not. `device_names`: the devices served without a database (-dlist).
  static dev::Status init(const Options& options, const std::vector<std::string>& device_names);
  // Tango::Util::init and server_init: the devices are exported and served (by omniORB's
  // threads) when this returns. `on_shutdown` runs once, from Tango's shutdown path
  // (a signal, the admin device's Kill), before the ORB stops: stop motion there.
  // One FrontEnd per process. Errors: INVALID_VALUE (a bad address), INTERNAL (Tango's
  // DevFailed, its description).
  static dev::Result<std::unique_ptr<FrontEnd>> start(const Options& options, const dev::Registry& registry,
                                                      server::DeviceLocks& locks, std::function<void()> on_shutdown);
  ~FrontEnd();
  FrontEnd(const FrontEnd&) = delete;
  FrontEnd& operator=(const FrontEnd&) = delete;

  // Tango's server loop, on the calling thread (main()); returns once Tango has shut
  // down. SIGHUP is unblocked in the calling thread first, so that it reaches the
  // daemon's own handler (the main thread takes a signal sent to the process before
  // Tango's signal thread does) instead of stopping the server, as Tango would.
  void run();
  // What a client names: "tango://127.0.0.1:PORT/DEVICE#dbase=no" or "DEVICE" (database).
  std::string url(const std::string& device) const;

 private:
  FrontEnd() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hexapod::tango
