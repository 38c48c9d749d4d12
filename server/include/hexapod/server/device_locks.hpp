#pragma once
// Device locking in the Tango manner: an operator's connection may lock a device;
// while it holds the lock, other connections' writes and moving commands are
// refused with who holds it. The lock ends with unlock or when its holder's
// connection closes. Stop and Abort are never held back by a lock.
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "hexapod/devices/error.hpp"

namespace hexapod::server {

struct LockHolder {
  std::uint64_t session = 0;  // connection id
  std::string who;            // "alice (operator) from 10.0.0.5:40122"
  double since = 0;           // s since the Unix epoch
  std::string describe() const;  // "alice (operator) from 10.0.0.5:40122, connection 3, since 21:40:05 UTC"
};

class DeviceLocks {
 public:
  // Takes the lock, or says LOCKED and who holds it. Locking again is no error.
  dev::Status lock(const std::string& device, const LockHolder& holder);
  // Releases the lock of `session`; LOCKED when another holds it, NOT_ALLOWED when nobody does.
  dev::Status unlock(const std::string& device, std::uint64_t session);
  // Refusal for `session` to act on `device` (LOCKED, naming the holder), if another holds it.
  std::optional<dev::Error> refusal(const std::string& device, std::uint64_t session, const std::string& action) const;
  std::optional<LockHolder> holder(const std::string& device) const;
  // When a connection closes: every device it held, released.
  std::vector<std::string> release_all(std::uint64_t session);

 private:
  mutable std::mutex mutex_;
  std::map<std::string, LockHolder> locks_;
};

}  // namespace hexapod::server
