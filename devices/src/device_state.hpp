#pragma once
// The hexapod device's state machine: its state, its status text, the faults in
// force and their history, and the one table of what a request may do in each state
// (refusal). A plain part, called with the device mutex held.
#include <cstddef>
#include <deque>
#include <functional>
#include <optional>
#include <string>

#include "hexapod/devices/device.hpp"

namespace hexapod::dev {

// What a request needs of the state; refusal() says, per state, why it may not.
enum class Gate {
  configure,  // a setting that may not change during a move (frames, pivot, speed limits)
  at_rest,    // a command for a platform at rest: Init, Reset, Off, AdoptPosition
  motors_on,  // On
  motion,     // a command that starts motion (MoveTo, Home, Trajectory, ...)
  place,      // what needs the platform's place known: Reach, SavePosition
};

struct FaultRecord {
  double time = 0;    // s since the Unix epoch
  std::string cause;  // the status text of the fault
  bool link = false;  // a fault of the link to the controller (clears itself once it is back)
};

class DeviceState {
 public:
  // Faults kept in the `faults` attribute, newest last.
  static constexpr std::size_t kFaultHistory = 16;

  // `name` names the device in the log; `on_moving` is called on entering MOVING (the
  // worker then supervises at the supervision rate).
  DeviceState(std::string name, std::function<void()> on_moving)
      : name_(std::move(name)), on_moving_(std::move(on_moving)) {}

  DevState state() const { return state_; }
  const std::string& status() const { return status_; }
  bool moving() const { return state_ == DevState::MOVING; }
  bool in_fault() const { return state_ == DevState::FAULT; }

  void set(DevState s, std::string text);
  // The status text alone (a move's progress), the state unchanged.
  void say(std::string text) { status_ = std::move(text); }

  // Enters FAULT with `cause`, or, when already in FAULT, keeps the first cause in
  // Status and adds this one to the history: the root cause is what a person needs.
  void raise_fault(const std::string& cause, bool link);
  void leave_fault();
  // A fault of the link alone is in force: it ends once the drive reads again.
  bool link_fault_only() const { return in_fault() && !needs_init_ && !first_fault_.empty(); }
  const std::string& first_fault() const { return first_fault_; }
  Json faults_json() const;

  // Why a request of `gate` may not run in the present state, naming `what` where the
  // words need it ("user_frame cannot change during a move"); nothing when it may.
  // The readiness of the platform (homed, an estimate) is the device's to add.
  std::optional<Error> refusal(Gate gate, const std::string& what = {}) const;

 private:
  std::string name_;
  std::function<void()> on_moving_;
  DevState state_ = DevState::INIT;
  std::string status_ = "initialising";
  // The FAULT in force: the first cause stays in Status, later ones join the history.
  std::deque<FaultRecord> history_;
  bool needs_init_ = false;  // a fault of the hexapod itself is among the causes
  std::string first_fault_;
};

}  // namespace hexapod::dev
