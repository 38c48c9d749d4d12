// The JSON port's lock and Tango's, one lock (lock_mirror.hpp).
#include "lock_mirror.hpp"

#include <fmt/format.h>

#include "hexapod/tango/front_end.hpp"
#include "tango_types.hpp"

namespace hexapod::tango {

std::optional<dev::Error> LockMirror::refusal(const std::string& device, const std::string& action) const {
  return locks_.refusal(device, kTangoSession, action);
}

std::optional<dev::Error> LockMirror::tango_lock_refusal(const std::string& device) const {
  const auto holder = locks_.holder(device);
  if (!holder || holder->session == kTangoSession) return std::nullopt;
  return dev::Error{dev::reason::kLocked, fmt::format("{} is locked by {} on the JSON port: ask them to unlock it, "
                                                      "or wait until they disconnect",
                                                      device, holder->describe())};
}

void LockMirror::sync(const std::string& device, Tango::DeviceImpl& impl) {
  std::lock_guard lock(mutex_);
  if (impl.is_device_locked() && impl.valid_lock()) {
    std::string who = "a Tango client";
    if (const Tango::client_addr* locker = impl.get_locker())
      who = fmt::format("a Tango client (pid {}) at {}", static_cast<long>(locker->client_pid), locker->client_ip);
    (void)locks_.lock(device, server::LockHolder{kTangoSession, who, dev::wall_clock_now()});
    expires_[device] = dev::wall_clock_now() + impl.get_lock_validity();
  } else if (expires_.erase(device) > 0) {
    (void)locks_.unlock(device, kTangoSession);
  }
}

void LockMirror::expire(double now) {
  std::lock_guard lock(mutex_);
  for (auto it = expires_.begin(); it != expires_.end();) {
    if (now > it->second) {
      (void)locks_.unlock(it->first, kTangoSession);
      it = expires_.erase(it);
    } else {
      ++it;
    }
  }
}

}  // namespace hexapod::tango
