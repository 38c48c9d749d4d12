// The Galil drive's motion starts: a planned move (cam or PVT, through the sequencer
// and GalilControllerPort), point-to-point leg moves, jogs, the index search of homing
// (FI) and define position (DP/DE). Every start is one BG, timed (begin_motion).
#include <fmt/format.h>

#include "galil_drive_parts.hpp"

namespace hexapod::dev {

using galil_detail::axes_of;
using galil_detail::kLetters;
using galil_detail::round_steps;

DriveResult GalilDrive::execute(const motion::MovePlan& plan) {
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("the move");
  if (auto s = connected_for("the move"); !s.ok()) return s;
  if (sequencer_.running()) return {DriveStatus::busy, "a move is in progress: stop it first"};
  if (plan.null_move()) return drive_ok();
  plan_leg_acceleration_ = plan.max_leg_acceleration;
  port_.set_pvt_start_commands("");
  if (triggers_)
    if (auto s = start_triggers(plan); !s.ok()) return s;
  DriveResult begun = sequencer_.begin(plan);
  if (!begun.ok() && triggers_) disarm_triggers(true);
  return begun;
}

DriveResult GalilDrive::move_legs(const LegVector& target_deltas, double speed, double acceleration) {
  LegReadings now;
  if (auto s = read(now); !s.ok()) return s;
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("the leg moves");
  if (sequencer_.running() || now.any_moving()) return {DriveStatus::busy, "a motion is in progress: stop it first"};
  const double steps_per_mm = config_.legs.motor_steps_per_mm;
  std::array<bool, 6> axes{};
  for (int i = 0; i < 6; ++i) {
    // Closed on the encoder: the motor travels what the leg still lacks.
    const std::int64_t steps = round_steps((target_deltas[i] - now.encoder[i]) * steps_per_mm);
    if (steps == 0) continue;
    axes[static_cast<std::size_t>(i)] = true;
    if (auto s = send(fmt::format("SP{0}={1};AC{0}={2};DC{0}={2};PR{0}={3}", kLetters[i], round_steps(speed * steps_per_mm),
                                  round_steps(acceleration * steps_per_mm), steps));
        !s.ok())
      return s;
  }
  const std::string letters = axes_of(axes);
  return letters.empty() ? drive_ok() : begin_motion(letters);
}

DriveResult GalilDrive::jog(const LegVector& speeds) {
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("the jog");
  if (auto s = connected_for("the jog"); !s.ok()) return s;
  const double steps_per_mm = config_.legs.motor_steps_per_mm;
  const auto accel = round_steps(config_.legs.max_acceleration * steps_per_mm);
  std::array<bool, 6> axes{};
  for (int i = 0; i < 6; ++i) {
    if (speeds[i] == 0) continue;
    axes[static_cast<std::size_t>(i)] = true;
    if (auto s = send(fmt::format("AC{0}={1};DC{0}={1};JG{0}={2}", kLetters[i], accel, round_steps(speeds[i] * steps_per_mm)));
        !s.ok())
      return s;
  }
  const std::string letters = axes_of(axes);
  return letters.empty() ? drive_ok() : begin_motion(letters);
}

DriveResult GalilDrive::find_index(const std::array<bool, 6>& legs, double speed) {
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("the index search (FI)");
  if (auto s = connected_for("the index search (FI)"); !s.ok()) return s;
  const double steps_per_mm = config_.legs.motor_steps_per_mm;
  for (int i = 0; i < 6; ++i) {
    if (!legs[static_cast<std::size_t>(i)]) continue;
    // FI returns to the index at HV (Galil's FI): the return runs at the search's speed.
    const auto steps = round_steps(speed * steps_per_mm);
    if (auto s = send(fmt::format("JG{0}={1};HV{0}={2};FI{0}", kLetters[i], steps, steps < 0 ? -steps : steps)); !s.ok())
      return s;
  }
  const std::string letters = axes_of(legs);
  return letters.empty() ? drive_ok() : begin_motion(letters);
}

DriveResult GalilDrive::define_position(const LegVector& deltas) {
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("define position (DP, DE)");
  if (auto s = connected_for("define position (DP, DE)"); !s.ok()) return s;
  for (int i = 0; i < 6; ++i) {
    if (auto s = send(fmt::format("DP{0}={1};DE{0}={2}", kLetters[i], round_steps(deltas[i] * config_.legs.motor_steps_per_mm),
                                  round_steps(deltas[i] * config_.legs.encoder_counts_per_mm)));
        !s.ok())
      return s;
  }
  return drive_ok();
}

}  // namespace hexapod::dev
