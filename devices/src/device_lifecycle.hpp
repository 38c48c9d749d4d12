#pragma once
// The hexapod device's life: start-up and shutdown, Init and Reset, On and Off, Stop
// and Abort, how a command is run against the stop fence, and the worker's cycle
// (read the drive, solve, supervise, publish). Called with the device mutex held,
// unless a function says otherwise.
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>

#include "hexapod/devices/device.hpp"
#include "hexapod/devices/device_schema.hpp"

namespace hexapod::dev {

struct DeviceParts;

// Restores the properties, configures and activates the drive: ON, STANDBY or FAULT.
void bring_up(DeviceParts& d);
// At shutdown: a move in progress is stopped, the properties saved.
void bring_down(DeviceParts& d);

// Init (`init`) and Reset: clear a fault whose cause is gone; Init reconnects first.
Result<Json> recover(DeviceParts& d, bool init);
Result<Json> motors_on(DeviceParts& d);
Result<Json> motors_off(DeviceParts& d);

// Stop and Abort, WITHOUT the device mutex: the drive is told at once (another command
// may hold the mutex across a call to a slow controller), then the state follows under it.
Result<Json> stop_now(DeviceParts& d, bool abort);

// Runs a command's row with `lock` (the device mutex) held. One that plans motion,
// given just after Init or Reset or while a Stop is being carried out, waits for the
// first reading after it; `stops_when_sent` (the stop fence when it was sent) refuses
// it once a Stop or Abort was sent after it.
// `body`, when given, runs in place of the row's handler under the same rules.
Result<Json> run_command(DeviceParts& d, const CommandSpec& spec, const Json& argument,
                         std::unique_lock<std::mutex>& lock, std::uint64_t stops_when_sent,
                         const std::function<Result<Json>(const Json&)>& body = {});

// A command by name, as a write that moves runs one: the device mutex taken here, the
// stop fence the write's (ScopedWriteFence) or now's. `body` as run_command takes it
// (an axis write: MoveTo's rules, with the merge window).
Result<Json> run_named(DeviceParts& d, const std::string& command, const Json& argument,
                       const std::function<Result<Json>(const Json&)>& body = {});
// The stop fence of the write being served on this thread (HexapodDevice::write_fenced):
// the move a write makes runs through run_named on the same thread, within the call.
class ScopedWriteFence {
 public:
  explicit ScopedWriteFence(std::uint64_t stops_when_sent);
  ~ScopedWriteFence();
  ScopedWriteFence(const ScopedWriteFence&) = delete;
  ScopedWriteFence& operator=(const ScopedWriteFence&) = delete;
};

// One cycle of the worker, WITHOUT the device mutex (it takes it in turns around the
// drive's read and the solve). `publish`: an estimate period is due (the recorder's row
// and the update events); a cycle in between, at the supervision rate, supervises and
// records only a plan's end or a change of state.
void cycle(DeviceParts& d, bool publish = true);
// Whether the worker must read at the supervision rate; wakes it when it must.
void watch_motion(DeviceParts& d);

}  // namespace hexapod::dev
