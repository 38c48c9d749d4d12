// The Galil drive's trigger output for fly scans: the DMC program of thread 1 downloaded
// and armed (galil_trigger_program.hpp), started with the PVT plan, halted at the plan's
// end, Stop or Abort, and the rising edges it fired read back in plan time.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "galil_drive_parts.hpp"
#include "hexapod/devices/galil_trigger_program.hpp"
#include "hexapod/protocol/galil_record.hpp"

namespace hexapod::dev {

DriveResult GalilDrive::arm_triggers(const TriggerPlan& t) {
  // Bad input changes nothing, on the controller or here.
  if (auto refused = check_trigger_plan(t, 1.0 / galil_trigger::kSamplesPerSecond)) return *refused;
  if (t.times.size() > galil_trigger::kMaxTriggers)
    return {DriveStatus::rejected, fmt::format("{} trigger times: at most {} (the controller's array memory)",
                                               t.times.size(), galil_trigger::kMaxTriggers)};
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("arming the triggers");
  if (auto s = connected_for("arming the triggers"); !s.ok()) return s;
  if (sequencer_.running()) return {DriveStatus::busy, "a move is in progress: arm the triggers before it"};
  disarm_triggers(true);
  fired_.clear();
  // DL is refused while a program runs (TC 7): the trigger thread's is halted here; a
  // program of the user's in another thread is reported as the controller refuses it.
  if (auto s = send(fmt::format("HX{}", galil_trigger::kThread)); !s.ok()) return s;
  std::string download = "DL\r";
  for (const std::string& line :
       galil_trigger::program(t.output, galil_trigger::width_samples(t.pulse_width), t.times.size()))
    download += line + "\r";
  download += "\\";  // the end of the download
  const auto timeout = command_timeout();
  if (const auto r = link_.command_bytes(download, 2, timeout); !r.ok()) {
    if (!link_.connected()) lost_ = true;
    return from(r, "downloading the trigger program (DL)");
  }
  const std::size_t n = t.times.size();
  if (auto s = send("DA hxr[],hxup[]"); !s.ok()) return s;
  if (auto s = send(fmt::format("DM hxr[{0}],hxup[{0}]", n)); !s.ok()) return s;
  for (const std::string& line : galil_trigger::rise_lines(t.times))
    if (auto s = send(line); !s.ok()) return s;
  if (auto s = send(fmt::format("CB{}", t.output)); !s.ok()) return s;
  triggers_ = ArmedTriggers{t, false, 0};
  return drive_ok();
}

DriveResult GalilDrive::start_triggers(const motion::MovePlan& plan) {
  const TriggerPlan& t = triggers_->plan;
  if (plan.mode != motion::ExecutionMode::pvt)
    return {DriveStatus::rejected, fmt::format("the armed triggers need a PVT plan; this plan runs as {}",
                                               motion::to_string(plan.mode))};
  const double first = t.times.front(), last = t.times.back() + t.pulse_width;
  const double begin = plan.pvt.start_time_s, end = plan.pvt.start_time_s + plan.pvt.duration_s;
  // Before the PVT the take-up runs for a time the host's latency stretches: a pulse
  // there cannot be timed to the plan's clock.
  if (first < begin)
    return {DriveStatus::rejected, fmt::format("trigger 1 at {} s is before the plan's PVT part begins ({} s)", first, begin)};
  if (last > end)
    return {DriveStatus::rejected, fmt::format("the last trigger ends at {} s, after the plan's PVT part ends ({} s)", last, end)};
  if (auto s = send(galil_trigger::start_variables(begin)); !s.ok()) return s;
  if (auto s = send(fmt::format("XQ {},{}", galil_trigger::kLabel, galil_trigger::kThread)); !s.ok()) return s;
  port_.set_pvt_start_commands("hxt0=TIME;hxrun=1");
  triggers_->started = true;
  triggers_->pvt_start_s = begin;
  return drive_ok();
}

DriveResult GalilDrive::upload_edges(std::vector<double>& edges) {
  edges.clear();
  std::string text;
  if (auto s = send("MG hxk,hxt0", &text); !s.ok()) return s;
  const auto head = protocol::parse_galil_numbers(text);
  if (!head || head->size() != 2) return {DriveStatus::rejected, "MG hxk,hxt0 answered '" + printable_reply(text) + "'"};
  const double t0 = (*head)[1];
  if (t0 == 0) return drive_ok();  // BT has not run: nothing fired
  const std::size_t n = triggers_->plan.times.size();
  // hxk pulses are complete; the next one may be high already (its hxup set, not 0).
  const std::size_t count = std::min(n, static_cast<std::size_t>(std::max(0.0, (*head)[0])) + 1);
  for (std::size_t first = 0; first < count;) {
    const std::vector<std::string> lines = galil_trigger::upload_lines(first, count - first);
    if (auto s = send(lines.front(), &text); !s.ok()) return s;
    const auto values = protocol::parse_galil_numbers(text);
    if (!values || values->empty()) return {DriveStatus::rejected, "'" + lines.front() + "' answered '" + printable_reply(text) + "'"};
    for (double v : *values)
      if (v != 0) edges.push_back(triggers_->pvt_start_s + (v - t0) / galil_trigger::kSamplesPerSecond);
    first += values->size();
  }
  return drive_ok();
}

void GalilDrive::disarm_triggers(bool halt_program) {
  port_.set_pvt_start_commands("");
  if (!triggers_) return;
  if (link_.connected()) {
    // The program first (no pulse after this), then the output low (a pulse cut short).
    if (halt_program) (void)send(fmt::format("HX{}", galil_trigger::kThread));
    (void)send(fmt::format("CB{}", triggers_->plan.output));
    if (triggers_->started) {
      if (auto s = upload_edges(fired_); !s.ok()) spdlog::warn("galil: reading the fired triggers: {}", s.message);
    }
  }
  triggers_.reset();
}

DriveResult GalilDrive::fired_triggers(std::vector<double>& edges) {
  DriveLock lock(*this, ForCommand{});
  if (!lock.owns_lock()) return not_sent_while_busy("reading the fired triggers");
  if (!triggers_ || !triggers_->started) {
    edges = fired_;
    return drive_ok();
  }
  if (auto s = connected_for("reading the fired triggers"); !s.ok()) return s;
  return upload_edges(edges);
}

}  // namespace hexapod::dev
