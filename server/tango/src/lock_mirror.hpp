#pragma once
// One lock per device, whichever front end takes it: a Tango client's lock (the admin
// device's LockDevice, UnLockDevice, ReLockDevices) is mirrored into the JSON port's
// (server::DeviceLocks, under kTangoSession), a JSON client's lock refuses a Tango lock,
// and a Tango lock that expired without an unlock (a client that died) is released.
// Thread-safe: its own mutex, taken under none of the front end's others, and before
// DeviceLocks' (a leaf).
#include <map>
#include <mutex>
#include <optional>
#include <string>

#include <tango.h>

#include "hexapod/server/device_locks.hpp"

namespace hexapod::tango {

class LockMirror {
 public:
  explicit LockMirror(server::DeviceLocks& locks) : locks_(locks) {}

  // Refusal for a Tango client to `action` ("write z", "command MoveTo") `device`: a
  // JSON client holds it.
  std::optional<dev::Error> refusal(const std::string& device, const std::string& action) const;
  // Refusal of a Tango lock of `device` (LockDevice): a JSON client holds it.
  std::optional<dev::Error> tango_lock_refusal(const std::string& device) const;
  // Tango's lock of `device` (`impl`, just changed by a lock command on this thread)
  // into the JSON port's: held as Tango holds it, with its validity, or released.
  void sync(const std::string& device, Tango::DeviceImpl& impl);
  // The JSON port's locks of Tango locks whose validity ended by `now` (s since the
  // epoch) without a relock or an unlock, released.
  void expire(double now);

 private:
  server::DeviceLocks& locks_;
  std::mutex mutex_;                      // expires_
  std::map<std::string, double> expires_;  // by registry device name: s since the epoch, from the last lock or relock
};

}  // namespace hexapod::tango
