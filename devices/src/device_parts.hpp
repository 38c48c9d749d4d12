#pragma once
// The parts of a hexapod device (HexapodDevice is their facade). Each part owns its
// data; every function of a part, and every function that takes DeviceParts, is
// called with the device mutex (`mutex`) held unless it says otherwise.
//
// Where each concept lives:
//   device_state      state, status, faults, the refusal table
//   set_point         the set point, the frames, the pivot
//   reachability      machine checks, user limits, Reach (pure)
//   command_args      JSON arguments to typed requests (pure)
//   device_readings   reported values and the readings' qualities
//   motion_recorder   the data recorder's ring and its rows
//   fly_scan_run      a fly scan: approach, line, result
//   motion_commands   moves: MoveTo, Trajectory, Home, CheckMove, ...
//   axis_moves        per-axis writes: merge window, defer, retargets, moving axes
//   published_limits  each axis' reachable interval, as the front ends publish it
//   device_settings   frames, limits, stored positions, the properties file
//   device_lifecycle  start, Init/Reset, On/Off, Stop/Abort, the worker's cycle
//   hexapod_schema    the attributes and commands, one row each
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>

#include "axis_moves.hpp"
#include "device_readings.hpp"
#include "device_state.hpp"
#include "estimate_worker.hpp"
#include "fly_scan_run.hpp"
#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/devices/device_schema.hpp"
#include "hexapod/devices/hexapod_device.hpp"
#include "hexapod/devices/move_supervisor.hpp"
#include "hexapod/devices/property_store.hpp"
#include "hexapod/devices/stored_positions.hpp"
#include "hexapod/devices/user_limits.hpp"
#include "motion_recorder.hpp"
#include "published_limits.hpp"
#include "reachability.hpp"
#include "set_point.hpp"
#include "update_notifier.hpp"

namespace hexapod::dev {

// Stops and Aborts as they go out: read and written without the device mutex.
struct StopFence {
  // Stops and Aborts sent, counted as they arrive at the server and again as they run
  // (Device::stop_sent): a command sent before one is refused if it would start motion.
  std::atomic<std::uint64_t> stops_sent{0};
  // Stops and Aborts whose drive call went out (without the mutex) and whose state
  // change is not yet made (under it): meanwhile the worker starts nothing and a move waits.
  std::atomic<int> stops_in_flight{0};
};

// The leg speed and acceleration limits in force and the user's axis limits.
struct MotionSettings {
  double speed = 0;         // mm/s, leg speed limit
  double acceleration = 0;  // mm/s^2, leg acceleration limit
  UserLimits user_limits;   // {axis: [min, max]} in the user frame (mm, deg)
};

struct DeviceParts {
  DeviceParts(config::HexapodConfig c, std::unique_ptr<Drive> d, const HexapodDeviceOptions& o);

  const config::HexapodConfig config;
  const HexapodDeviceOptions options;
  StopFence fence;
  std::unique_ptr<Drive> drive;  // a StopFirstDrive over the drive given
  PropertyStore store;

  mutable std::mutex mutex;  // the device mutex: guards everything below
  // Notified as an estimate is published or a Stop has landed (with `mutex`).
  std::condition_variable estimate_after_recovery;
  DeviceState status;
  SetPoint place;
  MotionSettings settings;
  StoredPositions positions;
  AxisMoves moves;
  PublishedLimits limits;
  LatestEstimate latest;
  // Counts commands given to the drive; a reading taken before the latest command
  // must not be judged against it (it would show the legs not yet moving).
  std::uint64_t command_epoch = 0;
  // Counts Init and Reset: a drive failure read before one of them is not a fault of
  // the state it made (the worker's read may have begun before the controller recovered).
  std::uint64_t recoveries = 0;
  // The running command's hold on `mutex` (run_command): a command whose drive calls
  // may wait on the network (Init reconnects) lets go of it across them, so that reads,
  // the worker and other front ends do not wait behind the controller.
  std::unique_lock<std::mutex>* command_lock = nullptr;
  MoveSupervisor supervisor;
  MotionRecorder recorder;
  FlyScanRun fly;
  Readout readout;
  DeviceSchema schema;  // declared once (hexapod_schema.cpp), then only read
  UpdateNotifier notifier;  // its own mutex; called without `mutex`
  Estimator estimator;      // the worker's thread only (pivot changes go through SetPoint)
  EstimateWorker worker;    // its own thread and mutex; last, so that it ends first

  bool homed() const { return drive->positions_known(); }
  DevState idle_state() const { return homed() ? DevState::ON : DevState::STANDBY; }
  std::string ready_text() const { return homed() ? "ready" : "ready, not homed: send Home before moving"; }
  bool estimate_since_recovery() const { return latest.recoveries_at == recoveries; }
  ReachView reach() const { return {config, place, settings.user_limits}; }
  const Estimate& estimate() const { return latest.estimate; }
};

}  // namespace hexapod::dev
