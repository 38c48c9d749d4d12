#pragma once
// Axis moves as per-axis motor clients make them (a Sardana motor, an EPICS motor record,
// an ophyd or bliss axis per axis, each writing its own axis a few ms after the other):
//  - the merge window: writes that arrive before the move they would join has started
//    become one straight-line move to the merged target;
//  - deferred moves (EPICS pmac's convention): while `defer` is on, writes only set the
//    pending target; turning it off starts one move to it;
//  - retargets: a write during a straight move replaces the written axes of its target;
//  - writes that change nothing complete at once;
//  - which axes change along the present path (their `moving` flag and CHANGING quality).
// Called with the device mutex held.
#include <array>
#include <cstdint>
#include <optional>
#include <string>

#include "command_args.hpp"

namespace hexapod::dev {

struct DeviceParts;

// The merge window: a move starts kMergeQuiet_s after the last write that joined it, at
// most kMergeLongest_s after the first. Quiet: a motor group's per-axis writes come about
// 1 ms apart over Tango or TCP, a write_attributes' within microseconds; 5 ms delays a lone
// write by no more than the worker's period (1 ms at 1 kHz) plus 5 ms. Longest: six axes
// written one after another still join, and a stream of writes cannot hold a move back.
inline constexpr double kMergeQuiet_s = 0.005;    // s
inline constexpr double kMergeLongest_s = 0.025;  // s

// A target the axis writes have set that no move runs to yet.
struct PendingMove {
  Pose target;                    // about the pivot
  double first_write_s = 0;       // s, steady clock, the write that opened it
  double last_write_s = 0;        // s, steady clock, the last write that joined it
  std::uint64_t stops_when_written = 0;  // the stop fence as of its last write: a Stop since cancels it
  bool deferred = false;          // waits for `defer` to be turned off, not for the window
};

class AxisMoves {
 public:
  const std::optional<PendingMove>& pending() const { return pending_; }
  bool deferring() const { return defer_; }
  // Whether axis a (0..5) changes along the present path; false at rest.
  bool axis_moving(int a) const { return moving_[a]; }
  const std::array<bool, 6>& moving() const { return moving_; }

  void set_defer(bool on) { defer_ = on; }
  void hold(PendingMove move) { pending_ = std::move(move); }
  std::optional<PendingMove> take() { return std::exchange(pending_, std::nullopt); }
  void forget_pending() { pending_.reset(); }
  void set_moving(const std::array<bool, 6>& axes) { moving_ = axes; }
  void add_moving(const std::array<bool, 6>& axes) {
    for (int a = 0; a < 6; ++a) moving_[a] = moving_[a] || axes[a];
  }
  void all_moving() { moving_.fill(true); }
  void at_rest() { moving_.fill(false); }
  // Whether the window of a pending, not deferred move has closed at `now_s` (steady).
  bool due(double now_s) const {
    return pending_ && !pending_->deferred &&
           (now_s - pending_->last_write_s >= kMergeQuiet_s || now_s - pending_->first_write_s >= kMergeLongest_s);
  }

 private:
  std::optional<PendingMove> pending_;
  bool defer_ = false;
  std::array<bool, 6> moving_{};
};

// Seconds on the steady clock: the merge window's.
double steady_now_s();

// The axes whose value in the user frame differs between two platform poses (about the
// pivot) by more than a millionth of their resolution (the frames' rounding).
std::array<bool, 6> changed_axes(const DeviceParts& d, const Pose& from, const Pose& to);

// How a request at rest starts: at once (MoveTo, MoveRelative: a command names every axis
// it moves, and its reply says whether the move started), or through the merge window (an
// axis attribute's write: a per-axis client writes the other axes next).
enum class AxisWrite { at_once, merged };

// MoveTo and MoveRelative, and every axis write: `argument` as axis_request takes it,
// relative to the pending target, the running move's target or the set point. With an
// open merge window it joins it; during a straight move it retargets; with `defer` on it
// only sets the pending target; at rest it starts as `how` says (a whole pose at once).
Result<Json> move_axes(DeviceParts& d, const Json& argument, bool relative, AxisWrite how = AxisWrite::at_once);
// `defer` written: on holds later writes; off starts one move to the pending target.
Status write_defer(DeviceParts& d, bool on);
// The worker, once per cycle after the supervisor's step: starts a pending move whose
// window has closed (or drops it when a Stop came since).
void start_due_move(DeviceParts& d);
// Stop, Abort, Init, Reset, Off: a pending move never starts after them. Whether one was.
bool cancel_pending(DeviceParts& d);
// The axes' set values as a client reads them: the pending target while there is one.
const Pose& written_target(const DeviceParts& d);

}  // namespace hexapod::dev
