#pragma once
// What the rooms of GalilDrive share (private to devices/src): the drive's lock, the
// bounds of its waits, and the helpers that spell per-axis DMC commands. The rooms:
//   galil_drive.cpp          the facade: lifecycle (configure, activate, deactivate),
//                            send(), the timeouts, the homed flag, describe()
//   galil_drive_link.cpp     connecting and re-synchronising: identity, claim, the
//                            record stream's UDP handle
//   galil_drive_records.cpp  read(): the data record (DR stream or QR), the
//                            controller's clock, the plan's stages stepped
//   galil_drive_motion.cpp   starting motion: a plan (cam or PVT), leg moves, jogs,
//                            the index search of homing, define position
//   galil_drive_stop.cpp     Stop and Abort (pending while the drive is busy), and the
//                            motion a reconnection finds left on the controller
//   galil_drive_triggers.cpp the fly scan's trigger program: arm, start, edges
#include <fmt/format.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>

#include "hexapod/devices/galil_drive.hpp"

namespace hexapod::dev {
namespace galil_detail {

using Clock = std::chrono::steady_clock;
inline constexpr char kLetters[] = "ABCDEF";
inline constexpr auto kMaxBackoff = std::chrono::milliseconds(5000);
// How long a Stop or Abort waits for the drive's lock before leaving itself pending: far
// more than one exchange with an answering controller (well under 10 ms), far less than
// a command or a connection waiting out its timeout on one that does not answer.
inline constexpr auto kStopLockWait = std::chrono::milliseconds(20);
// The longest that leftover motion may take to stand after its stop (a cam's master at
// a gentle deceleration from full speed takes seconds): beyond it the controller is
// not doing what it was told.
inline constexpr auto kMaxSettle = std::chrono::seconds(60);
// The bound of every exchange a Stop or Abort makes (the stop itself, a reconnection for
// it): a DMC answers ST in about a millisecond, and a Stop must not hang for the whole
// command timeout on a controller that has stopped answering. One that does not answer
// in time has its link closed, and the reconnection stops the motion when it answers.
inline constexpr auto kStopExchangeTimeout = std::chrono::milliseconds(150);
// How long a command under the device's mutex waits for the drive's lock held by one
// holder (the worker's exchange): far more than an answering controller takes (well
// under 10 ms), far less than an exchange waiting out its 1 s timeout on one that does
// not. Beyond it the command is refused: the device's mutex (and the gate that orders
// a motion start and a Stop) is not held behind a controller that does not answer.
inline constexpr auto kCommandLockPatience = std::chrono::milliseconds(250);

// steady_clock now, as held_since_ keeps it.
inline std::int64_t now_ticks() { return Clock::now().time_since_epoch().count(); }

inline std::int64_t round_steps(double v) { return static_cast<std::int64_t>(std::llround(v)); }

inline std::string axes_of(const std::array<bool, 6>& which) {
  std::string s;
  for (int i = 0; i < 6; ++i)
    if (which[static_cast<std::size_t>(i)]) s += kLetters[i];
  return s;
}

// "SP 1,2,3,4,5,6": one value per leg axis A-F.
template <class F>
std::string per_axis(const char* command, F value) {
  std::string s = std::string(command) + " ";
  for (int i = 0; i < 6; ++i) s += (i ? "," : "") + fmt::format("{}", value(i));
  return s;
}

// Raises a flag for a scope: the exchanges of a Stop or Abort (stopping_, which get
// the short timeout), a connection attempt (reconnecting_, which commands do not wait for).
struct FlagScope {
  explicit FlagScope(std::atomic<bool>& flag) : flag_(flag), was_(flag.exchange(true)) {}
  ~FlagScope() { flag_ = was_; }
  FlagScope(const FlagScope&) = delete;
  FlagScope& operator=(const FlagScope&) = delete;
  std::atomic<bool>& flag_;
  bool was_;
};

}  // namespace galil_detail

// The drive's lock: a Stop or Abort left pending while it was held is sent before the
// lock is given back, so no other command of this drive comes between (send() refuses
// every other meanwhile). On a link that is down, sending it means a connection attempt:
// a command under the device's mutex leaves that to the next holder (the worker's
// read(), a Stop), which sends it as it takes the lock.
class GalilDrive::DriveLock {
 public:
  explicit DriveLock(GalilDrive& drive) : drive_(drive), owned_(true), for_command_(false) {
    drive_.mutex_.lock();
    drive_.held_since_ = galil_detail::now_ticks();
    drive_.honour_pending_stop();  // one a command left (the link down)
  }
  DriveLock(GalilDrive& drive, std::chrono::milliseconds within)
      : drive_(drive), owned_(drive_.mutex_.try_lock_for(within)), for_command_(false) {
    if (owned_) drive_.held_since_ = galil_detail::now_ticks();
  }
  // A command under the device's mutex: waits for an exchange in progress, not for a
  // connection attempt nor for a holder that has had the lock for kCommandLockPatience
  // (owns_lock() false then: GalilDrive::not_sent_while_busy says which).
  DriveLock(GalilDrive& drive, ForCommand) : drive_(drive), owned_(false), for_command_(true) {
    using namespace std::chrono;
    const auto patience = duration_cast<Clock::duration>(galil_detail::kCommandLockPatience).count();
    while (!(owned_ = drive_.mutex_.try_lock_for(milliseconds(2)))) {
      if (drive_.reconnecting_.load()) return;
      const std::int64_t since = drive_.held_since_.load();
      if (since != 0 && galil_detail::now_ticks() - since > patience) return;
    }
    drive_.held_since_ = galil_detail::now_ticks();
    if (drive_.link_.connected()) drive_.honour_pending_stop();  // one a command left
  }
  ~DriveLock() {
    if (!owned_) return;
    if (!for_command_ || drive_.link_.connected()) drive_.honour_pending_stop();
    drive_.note_description();
    drive_.held_since_ = 0;
    drive_.mutex_.unlock();
  }
  DriveLock(const DriveLock&) = delete;
  DriveLock& operator=(const DriveLock&) = delete;
  bool owns_lock() const { return owned_; }

 private:
  using Clock = galil_detail::Clock;
  GalilDrive& drive_;
  bool owned_;
  bool for_command_;  // taken by a command under the device's mutex
};

}  // namespace hexapod::dev
