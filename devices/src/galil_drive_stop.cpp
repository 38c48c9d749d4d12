// The Galil drive's stop path: Stop and Abort take the drive's lock within a short
// bound or are left pending (sent before anything else when the exchange in progress
// ends); their exchanges have the short timeout. And the motion a reconnection finds
// left on the controller: stopped on its line, then watched until it stands.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "galil_drive_parts.hpp"
#include "hexapod/devices/galil_trigger_program.hpp"
#include "hexapod/motion/controller_limits.hpp"
#include "hexapod/protocol/galil_record.hpp"

namespace hexapod::dev {

using galil_detail::Clock;
using galil_detail::FlagScope;
using galil_detail::kMaxSettle;
using galil_detail::kStopExchangeTimeout;
using galil_detail::kStopLockWait;

DriveResult GalilDrive::stop() {
  DriveLock lock(*this, kStopLockWait);
  if (!lock.owns_lock()) {
    // Busy with a controller that does not answer: the stop goes first once it does.
    PendingStop none = PendingStop::none;
    pending_stop_.compare_exchange_strong(none, PendingStop::stop);
    if (lost_.load()) return link_down_while_busy("Stop");
    return {DriveStatus::ok, "stop pending: the controller has not answered the drive's last command yet; the Stop is "
                             "sent the moment it does, before anything else"};
  }
  // One left pending goes with this one (an Abort instead: it outranks a Stop).
  if (pending_stop_.exchange(PendingStop::none) == PendingStop::abort) return abort_now();
  return stop_now();
}

DriveResult GalilDrive::stop_now() {
  const FlagScope scope(stopping_);
  // A closed link is reconnected at once (no back-off): the reconnection stops what
  // runs on the controller, on its line.
  auto stop_by_reconnecting = [&] {
    const DriveResult reconnected = ensure_connected(/*urgent=*/true);
    return reconnected.ok() || settling_ ? drive_ok() : reconnected;
  };
  if (link_.connected() && !link_.still_connected()) lost_ = true;
  if (!link_.connected()) return stop_by_reconnecting();
  if (settling_) return drive_ok();  // the leftover motion is being stopped already
  // The trigger program first (one command: no pulse after the stop), the legs at once
  // after it, then the output low and the edges read.
  if (triggers_) (void)send(fmt::format("HX{}", galil_trigger::kThread));
  const DriveResult stopped = sequencer_.stop();
  disarm_triggers(false);
  if (stopped.ok() || link_.connected()) return stopped;
  // The link went as the stop was sent. A controller that closed it is reconnected at
  // once, which stops the motion; one that did not answer in time gets the same on its
  // reconnection, as soon as it answers.
  if (stopped.status != DriveStatus::timeout) return stop_by_reconnecting();
  return {DriveStatus::ok, "the controller did not answer the Stop within " +
                               std::to_string(kStopExchangeTimeout.count()) +
                               " ms: its link is closed, and the reconnection stops the motion, on its line, the "
                               "moment the controller answers"};
}

DriveResult GalilDrive::abort() {
  DriveLock lock(*this, kStopLockWait);
  if (!lock.owns_lock()) {
    pending_stop_.store(PendingStop::abort);  // an Abort outranks a pending Stop
    if (lost_.load()) return link_down_while_busy("Abort");
    return {DriveStatus::ok, "abort pending: the controller has not answered the drive's last command yet; the Abort is "
                             "sent the moment it does, before anything else"};
  }
  pending_stop_.store(PendingStop::none);  // one left pending goes with this one
  return abort_now();
}

DriveResult GalilDrive::abort_now() {
  const FlagScope scope(stopping_);
  sequencer_.end();
  if (auto s = ensure_connected(/*urgent=*/true); !s.ok() && !link_.connected()) return s;
  // AB (without 1) also halts the programs; during a reconnection's settling it cuts
  // the leftover motion's deceleration short.
  const DriveResult r = send("AB");
  (void)send("EB0");
  disarm_triggers(false);
  return r;
}

DriveResult GalilDrive::link_down_while_busy(const char* what) const {
  // Not a promise that it will be sent: the link is down and the drive is trying to
  // get it back; what stops the motion then is the reconnection itself.
  return {DriveStatus::not_connected,
          fmt::format("{} not sent: the link to {}:{} is down and the drive is reconnecting; the reconnection stops "
                      "the motion on its line before anything else",
                      what, spec_.host, spec_.port)};
}

void GalilDrive::honour_pending_stop() {
  const PendingStop pending = pending_stop_.exchange(PendingStop::none);
  if (pending == PendingStop::none) return;
  const DriveResult r = pending == PendingStop::abort ? abort_now() : stop_now();
  spdlog::warn("galil: the pending {} was sent: {}", pending == PendingStop::abort ? "Abort" : "Stop",
               r.ok() ? std::string("ok") : r.message);
}

DriveResult GalilDrive::stop_leftover_motion() {
  // A trigger program left running first (its pulses belong to a plan no longer ours):
  // this daemon's halted, its output low, the edges it fired kept for fired_triggers()
  // (a fly scan whose link dropped reports them); another daemon's halted.
  disarm_triggers(true);
  if (auto s = send(fmt::format("HX{}", galil_trigger::kThread)); !s.ok()) return s;
  const bool ours = sequencer_.running();
  sequencer_.end();
  std::string text;
  if (auto s = send("MG _BGM,_TVA,_TVB,_TVC,_TVD,_TVE,_TVF", &text); !s.ok()) return s;
  const auto v = protocol::parse_galil_numbers(text);
  if (!v || v->size() != 7)
    return {DriveStatus::rejected, "MG _BGM,_TVA.._TVF answered '" + printable_reply(text) + "': expected 7 numbers"};
  if ((*v)[0] != 0) {
    // A cam: the master decelerates at the DCM its plan set, and the engaged legs follow
    // it down the table: the platform stays on the plan's line.
    spdlog::warn("galil: {} cam move was running: its master stopped (STM), the legs follow it on the line",
                 ours ? "this daemon's" : "a");
    return send("STM");
  }
  std::array<double, 6> speeds{};
  bool any = false;
  for (int i = 0; i < 6; ++i) {
    speeds[static_cast<std::size_t>(i)] = (*v)[static_cast<std::size_t>(i) + 1];
    any = any || speeds[static_cast<std::size_t>(i)] != 0;
  }
  if (!any) return send("ST ABCDEFM");  // nothing moves; ST disengages any slave
  // Legs that run on their own (a take-up, PVT, a jog, homing): each braked in
  // proportion to its speed, so that all stand at once, the fastest at the plan's
  // deceleration (the configured one for motion this daemon did not start).
  const double acceleration = plan_leg_acceleration_ > 0 ? plan_leg_acceleration_ : config_.legs.max_acceleration;
  const motion::LegSteps dc = braking_in_one_time(speeds, acceleration * config_.legs.motor_steps_per_mm);
  spdlog::warn("galil: legs were moving (steps/s {:.0f}, {:.0f}, {:.0f}, {:.0f}, {:.0f}, {:.0f}): braked together "
               "at {:.3f} mm/s^2 at most",
               speeds[0], speeds[1], speeds[2], speeds[3], speeds[4], speeds[5], acceleration);
  if (auto s = send(fmt::format("DC {},{},{},{},{},{}", dc[0], dc[1], dc[2], dc[3], dc[4], dc[5])); !s.ok()) return s;
  return send("ST ABCDEF");
}

DriveResult GalilDrive::settle_leftover_motion() {
  if (!settling_) return drive_ok();
  auto failed = [&](DriveResult why) {
    link_.close();
    lost_ = true;
    settling_ = false;
    return why;
  };
  std::string text;
  if (auto s = send("MG _BGA,_BGB,_BGC,_BGD,_BGE,_BGF,_BGM", &text); !s.ok()) return failed(s);
  const auto moving = protocol::parse_galil_numbers(text);
  if (!moving || moving->size() != 7)
    return failed({DriveStatus::rejected, "MG _BGA.._BGM answered '" + printable_reply(text) + "': expected 7 numbers"});
  // Engaged legs read as moving while their master stands: the master alone says.
  if ((*moving)[6] != 0 || !std::all_of(moving->begin(), moving->end() - 1, [](double m) { return m == 0; })) {
    const bool master = (*moving)[6] != 0;
    if (!master) {
      // Only engaged legs of a standing master left: ST ends the cam where they are.
      std::string tv;
      if (auto s = send("MG _TVA,_TVB,_TVC,_TVD,_TVE,_TVF", &tv); !s.ok()) return failed(s);
      const auto v = protocol::parse_galil_numbers(tv);
      if (v && v->size() == 6 && std::all_of(v->begin(), v->end(), [](double x) { return x == 0; }))
        if (auto s = send("ST ABCDEFM"); !s.ok()) return failed(s);
    }
    if (Clock::now() > settle_deadline_)
      return failed({DriveStatus::rejected,
                     fmt::format("the axes still move {} s after they were stopped: check the controller",
                                 std::chrono::duration_cast<std::chrono::seconds>(kMaxSettle).count())});
    return {DriveStatus::not_connected, master ? "re-synchronising: the motion left on the controller is being "
                                                 "stopped (the cam's master decelerates; the legs follow it)"
                                               : "re-synchronising: the motion left on the controller is being "
                                                 "stopped (the legs decelerate)"};
  }
  if (auto s = send("EB0"); !s.ok()) return failed(s);
  // Re-synchronised means set up as configure() and activate() left it: a controller
  // that was power-cycled behind the link lost its setup and its motors are off.
  if (configured_) {
    DriveResult s = send_setup();
    if (s.ok() && motors_on_) s = send(std::string("SH ") + galil_setup::kAxes);
    if (!s.ok()) return failed(s);
  }
  settling_ = false;
  lost_ = false;
  spdlog::info("galil: re-synchronised: every axis stands, setup sent again and state re-read (homed: {})",
               positions_known_.load());
  return drive_ok();
}

}  // namespace hexapod::dev
