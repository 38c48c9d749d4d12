#include "device_lifecycle.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <exception>

#include "device_parts.hpp"
#include "device_settings.hpp"

namespace hexapod::dev {

namespace {

thread_local std::optional<std::uint64_t> t_write_fence;

// A fault of the link alone (the hexapod did nothing wrong) ends when the drive
// reads again: the drive has re-synchronised (stopped leftover motion, re-read its
// state), and the set point follows the pose the platform is at now.
void link_back(DeviceParts& d);

void reconcile_set_point(DeviceParts& d, const std::string& why) {
  if (!d.latest.valid() || d.latest.stale || !d.estimate_since_recovery()) {
    d.place.reconcile_pending = why;  // at the next valid estimate
    return;
  }
  d.place.reconcile(d.estimate().pose, d.supervisor.static_thresholds().pose, why, d.options.name,
                    [&d](const Pose& p) { return d.readout.pose(d.place, p); });
}

void link_back(DeviceParts& d) {
  const std::string was = d.status.first_fault();
  d.status.leave_fault();
  reconcile_set_point(d, "the link came back");
  const std::optional<std::string> rest = d.supervisor.rest_off_abandoned_line(d.estimate());
  if (rest)
    spdlog::warn("{}: the platform {}, where the motion left on the controller was stopped", d.options.name, *rest);
  d.status.set(d.idle_state(), "link to the controller is back and re-synchronised: " + d.ready_text() +
                                   (rest ? "; the platform " + *rest : std::string()) + " (the fault was: " + was + ")");
}

void apply(DeviceParts& d, const SupervisorOutcome& outcome) {
  if (!outcome.new_state) {
    if (outcome.progress && d.status.moving()) d.status.say(*outcome.progress);
    return;
  }
  if (*outcome.new_state == DevState::FAULT) d.status.raise_fault(outcome.status, !outcome.hexapod_fault);
  else d.status.set(*outcome.new_state, outcome.status);
  if (outcome.reconcile_set_point) reconcile_set_point(d, std::string("'") + outcome.status + "'");
  if (outcome.persist) persist(d);
}

// The reading failed: the link is lost (unless a fault or a recovery came first).
void lose_link(DeviceParts& d, const DriveResult& r, std::uint64_t recoveries_at_read) {
  // An Init in progress (its drive calls without the mutex) judges the link itself.
  if (d.status.in_fault() || recoveries_at_read != d.recoveries || d.status.state() == DevState::INIT) return;
  const std::string cause = std::string(to_string(r.status)) + ": " + r.message;
  if (d.fly.running()) d.fly.fail_on_lost_link(d, cause);
  cancel_pending(d);
  d.supervisor.abandon();
  d.status.raise_fault("drive: " + cause + ". The device recovers by itself once the controller answers again (or send Init)",
                       /*link=*/true);
}

// A good estimate: published, then the supervisor's step and the recorder's row.
void take_estimate(DeviceParts& d, const Estimate& e, std::uint64_t epoch_at_read, std::uint64_t recoveries_at_read,
                   bool publish) {
  d.latest.estimate = e;
  d.latest.have = true;
  d.latest.recoveries_at = recoveries_at_read;
  if (d.status.link_fault_only() && recoveries_at_read == d.recoveries) link_back(d);
  if (d.place.reconcile_pending) reconcile_set_point(d, *d.place.reconcile_pending);  // or again at the next one
  if (d.fly.amend_pending()) d.fly.amend_lost(d);
  // The row first, with the plan the reading was taken under: the reading that shows a
  // plan's end (the step below ends its phase) is the last row of that plan, and a fly
  // scan's last trigger is interpolated between it and the one before.
  const std::optional<RecorderRow> row = row_now(d);
  const Phase phase_before = d.supervisor.phase();
  // Nothing starts while a Stop is on its way (stop_now): the drive would refuse it.
  const bool stop_on_its_way = d.fence.stops_in_flight.load() > 0;
  const bool initialising = d.status.state() == DevState::INIT;
  if (epoch_at_read == d.command_epoch && !stop_on_its_way && !initialising) {
    apply(d, d.supervisor.step(d.estimate(), d.status.state()));
    start_due_move(d);  // a merge window that has closed
  }
  if (row && (publish || d.supervisor.phase() != phase_before)) d.recorder.ring().add(*row);
  if (!stop_on_its_way) d.fly.step(d);
}

}  // namespace

void bring_up(DeviceParts& d) {
  restore_properties(d);
  DriveResult r = d.drive->configure(d.config);
  if (r.ok()) r = d.drive->activate();
  if (!r.ok()) {
    // Not a link fault that clears itself: the drive was never configured.
    d.status.raise_fault(std::string("drive ") + d.drive->describe() + ": " + r.message +
                             ". Fix the connection or configuration, then send Init",
                         /*link=*/false);
  } else {
    d.status.set(d.idle_state(), d.ready_text());
  }
}

void bring_down(DeviceParts& d) {
  if (d.status.moving()) {
    d.drive->stop();
    d.supervisor.abandon();
    d.status.set(DevState::ON, "stopped: the daemon is shutting down");
  }
  persist(d);
}

Result<Json> recover(DeviceParts& d, bool init) {
  if (auto refusal = d.status.refusal(Gate::at_rest)) return *refusal;
  cancel_pending(d);
  d.supervisor.abandon();
  ++d.recoveries;
  DriveResult r = drive_ok();
  if (init) {
    d.status.set(DevState::INIT, "initialising the drive");
    // INIT refuses every other command meanwhile; the worker goes on reading.
    if (d.command_lock) d.command_lock->unlock();
    r = d.drive->configure(d.config);
    if (r.ok()) r = d.drive->activate();
    if (d.command_lock) d.command_lock->lock();
  }
  d.status.leave_fault();
  if (!r.ok()) {
    d.status.raise_fault("Init failed: " + r.message, /*link=*/false);
    return Error{reason::kDriveError, d.status.status()};
  }
  if (auto still = d.supervisor.standing_fault(d.estimate())) {
    d.status.raise_fault(*still, /*link=*/false);
    return Error{reason::kNotAllowed, "the cause is still there: " + *still};
  }
  d.place.reconcile_pending = init ? "Init" : "Reset";
  d.status.set(d.idle_state(), d.ready_text());
  return Json(d.status.status());
}

Result<Json> motors_on(DeviceParts& d) {
  if (auto refusal = d.status.refusal(Gate::motors_on)) return *refusal;
  const DriveResult r = d.drive->activate();
  if (!r.ok()) return Error{reason::kDriveError, "motors on failed: " + r.message};
  d.status.set(d.idle_state(), d.ready_text());
  return Json("on");
}

Result<Json> motors_off(DeviceParts& d) {
  if (auto refusal = d.status.refusal(Gate::at_rest)) return *refusal;
  cancel_pending(d);
  const DriveResult r = d.drive->deactivate();
  if (!r.ok()) return Error{reason::kDriveError, "motors off failed: " + r.message};
  d.status.set(DevState::OFF, "motors off: send On to move again");
  return Json("off");
}

// Meanwhile nothing starts motion (stops_in_flight): the worker skips its supervision
// step, a move waits, and the drive refuses a start from a command that was under way
// as the stop went out (StopFirstDrive).
Result<Json> stop_now(DeviceParts& d, bool abort) {
  ++d.fence.stops_in_flight;
  ++d.fence.stops_sent;
  DriveResult r = drive_ok();
  try {
    r = abort ? d.drive->abort() : d.drive->stop();
  } catch (const std::exception& e) {
    r = {DriveStatus::rejected, e.what()};
  }
  std::unique_lock lock(d.mutex);
  struct Landed {  // destroyed before `lock`: under the mutex, whatever returns
    DeviceParts& d;
    ~Landed() {
      --d.fence.stops_in_flight;
      d.estimate_after_recovery.notify_all();
    }
  } landed{d};
  ++d.command_epoch;
  const bool was_moving = d.status.moving();
  // A merge window's move never starts now; a deferred target is dropped with it.
  const bool before_start = cancel_pending(d) && d.supervisor.phase() == Phase::idle && was_moving;
  d.supervisor.request_stop(abort);
  d.fly.interrupt(abort ? "Abort" : "Stop");
  if (!r.ok()) {
    const std::string failed = std::string(abort ? "Abort" : "Stop") + " failed: " + r.message;
    // A link that is down already is the cause; a controller that refuses a stop is not.
    d.status.raise_fault(failed, r.status == DriveStatus::not_connected || r.status == DriveStatus::timeout);
    const std::string& status = d.status.status();
    return Error{reason::kDriveError, failed + (status != failed ? " (device FAULT since: " + status + ")" : "")};
  }
  if (before_start) {
    d.status.set(d.idle_state(), std::string(abort ? "aborted" : "stopped") + " before the move began: nothing moved");
    return Json(d.status.status());
  }
  if (was_moving)
    d.status.set(DevState::MOVING, abort ? "aborting: all legs stopping now" : "stopping: all legs decelerating together");
  // A drive that could not send it yet says so (a controller that does not answer).
  if (!r.message.empty()) return Json(r.message);
  if (!was_moving) return Json(abort ? "nothing to abort: the platform was at rest" : "nothing to stop: the platform was at rest");
  return Json(abort ? "aborted" : "stopping");
}

Result<Json> run_command(DeviceParts& d, const CommandSpec& spec, const Json& argument,
                         std::unique_lock<std::mutex>& lock, std::uint64_t stops_when_sent,
                         const std::function<Result<Json>(const Json&)>& body) {
  ++d.command_epoch;
  const bool plans = spec.info.moves && !spec.info.stops && !spec.info.recovers;
  const auto stop_sent_since = [&] { return d.fence.stops_sent.load() != stops_when_sent; };
  if (plans && stop_sent_since())
    return Error{reason::kNotAllowed, spec.info.name + " not begun: a Stop or Abort was sent after it"};
  if (plans && (!d.estimate_since_recovery() || d.fence.stops_in_flight.load() > 0)) {
    // The first reading after Init, or the end of a Stop sent before this command.
    const std::string waited_for =
        d.estimate_since_recovery() ? "an earlier Stop to be carried out" : "the first reading of the legs after Init";
    const auto limit = std::chrono::duration<double>(std::max(1.0, 50.0 / std::max(1.0, d.options.estimate_rate_hz)));
    d.estimate_after_recovery.wait_for(lock, limit, [&] {
      return (d.estimate_since_recovery() && d.fence.stops_in_flight.load() == 0) || d.status.in_fault() ||
             stop_sent_since();
    });
    if (stop_sent_since())
      return Error{reason::kNotAllowed, spec.info.name + " not begun: a Stop or Abort came while it waited for " + waited_for};
    if (d.fence.stops_in_flight.load() > 0)
      return Error{reason::kNotAllowed, spec.info.name + " not begun: a Stop sent before it is still being carried "
                                                         "out (the controller is slow to answer); send it again"};
  }
  struct Held {  // the command's hold on the mutex, for one that lets go of it across a drive call
    DeviceParts& d;
    ~Held() { d.command_lock = nullptr; }
  } held{d};
  d.command_lock = &lock;
  return body ? body(argument) : spec.run(argument);
}

ScopedWriteFence::ScopedWriteFence(std::uint64_t stops_when_sent) { t_write_fence = stops_when_sent; }
ScopedWriteFence::~ScopedWriteFence() { t_write_fence.reset(); }

Result<Json> run_named(DeviceParts& d, const std::string& command, const Json& argument,
                       const std::function<Result<Json>(const Json&)>& body) {
  const std::uint64_t fence = t_write_fence.value_or(d.fence.stops_sent.load());
  std::unique_lock lock(d.mutex);
  return run_command(d, *d.schema.command(command), argument, lock, fence, body);
}

void watch_motion(DeviceParts& d) {
  const bool moving = d.status.moving() || d.supervisor.phase() != Phase::idle || d.fly.running() ||
                      (d.latest.have && d.estimate().legs.any_moving());
  d.worker.supervise(moving, d.supervisor.supervision_rate_hz());
}

void cycle(DeviceParts& d, bool publish) {
  LegReadings readings;
  std::uint64_t epoch_at_read = 0, recoveries_at_read = 0, frames_at_solve = 0;
  {
    std::lock_guard lock(d.mutex);
    epoch_at_read = d.command_epoch;
    recoveries_at_read = d.recoveries;
  }
  const DriveResult r = d.drive->read(readings);
  const double now = wall_clock_now();
  DevState state_before = DevState::UNKNOWN;
  std::string status_before;
  {
    std::lock_guard lock(d.mutex);
    state_before = d.status.state();
    status_before = d.status.status();
    if (auto pivot = d.place.take_pending_pivot()) d.estimator.set_pivot(*pivot);
    frames_at_solve = d.place.frames_epoch();
  }
  std::optional<Estimate> e;
  if (r.ok()) e = d.estimator.update(readings, now);
  bool changed = false;
  {
    std::lock_guard lock(d.mutex);
    d.latest.stats = d.estimator.stats();
    d.latest.stale = !r.ok();
    if (!r.ok()) lose_link(d, r, recoveries_at_read);
    // Else unless solved about the pivot before a frame change: the next cycle solves about the new one.
    else if (frames_at_solve == d.place.frames_epoch()) take_estimate(d, *e, epoch_at_read, recoveries_at_read, publish);
    changed = d.status.state() != state_before || d.status.status() != status_before;
    if (r.ok() && d.limits.refresh(d)) changed = true;  // front ends publish the new limits
    watch_motion(d);
  }
  d.estimate_after_recovery.notify_all();
  if (publish || changed) d.notifier.notify();
}

}  // namespace hexapod::dev
