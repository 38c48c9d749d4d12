#include "hexapod/server/device_locks.hpp"

#include <ctime>
#include <fmt/format.h>

namespace hexapod::server {

namespace reason = dev::reason;

std::string LockHolder::describe() const {
  const auto seconds = static_cast<std::time_t>(since);
  std::tm utc{};
  gmtime_r(&seconds, &utc);
  char clock[16] = "";
  std::strftime(clock, sizeof clock, "%H:%M:%S", &utc);
  // A holder from another front end (the Tango front end's session ~0) has no connection of this port.
  if (session == ~std::uint64_t{0}) return fmt::format("{}, since {} UTC", who, clock);
  return fmt::format("{}, connection {}, since {} UTC", who, session, clock);
}

dev::Status DeviceLocks::lock(const std::string& device, const LockHolder& holder) {
  std::lock_guard guard(mutex_);
  const auto it = locks_.find(device);
  if (it != locks_.end() && it->second.session != holder.session)
    return dev::Error{reason::kLocked, fmt::format("{} is locked by {}: ask them to unlock it, or wait until they "
                                                   "disconnect",
                                                   device, it->second.describe())};
  if (it == locks_.end()) locks_.emplace(device, holder);
  return dev::ok_status();
}

dev::Status DeviceLocks::unlock(const std::string& device, std::uint64_t session) {
  std::lock_guard guard(mutex_);
  const auto it = locks_.find(device);
  if (it == locks_.end()) return dev::Error{reason::kNotAllowed, fmt::format("{} is not locked", device)};
  if (it->second.session != session)
    return dev::Error{reason::kLocked, fmt::format("{} is locked by {}, not by this connection: only its holder may "
                                                   "unlock it (the lock ends when they disconnect)",
                                                   device, it->second.describe())};
  locks_.erase(it);
  return dev::ok_status();
}

std::optional<dev::Error> DeviceLocks::refusal(const std::string& device, std::uint64_t session,
                                               const std::string& action) const {
  std::lock_guard guard(mutex_);
  const auto it = locks_.find(device);
  if (it == locks_.end() || it->second.session == session) return std::nullopt;
  return dev::Error{reason::kLocked, fmt::format("{}: {} is locked by {}; Stop and Abort are still accepted", action,
                                                 device, it->second.describe())};
}

std::optional<LockHolder> DeviceLocks::holder(const std::string& device) const {
  std::lock_guard guard(mutex_);
  const auto it = locks_.find(device);
  if (it == locks_.end()) return std::nullopt;
  return it->second;
}

std::vector<std::string> DeviceLocks::release_all(std::uint64_t session) {
  std::lock_guard guard(mutex_);
  std::vector<std::string> released;
  for (auto it = locks_.begin(); it != locks_.end();) {
    if (it->second.session == session) {
      released.push_back(it->first);
      it = locks_.erase(it);
    } else {
      ++it;
    }
  }
  return released;
}

}  // namespace hexapod::server
