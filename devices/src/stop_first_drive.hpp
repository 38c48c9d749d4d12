#pragma once
// A drive wrapper that orders motion starts behind Stops and Aborts.
#include <atomic>
#include <memory>
#include <mutex>

#include "hexapod/devices/drive.hpp"

namespace hexapod::dev {

// The drive as the device and its supervisor use it: no motion start overtakes a Stop
// or Abort. A start already on its way to the controller goes on, the Stop goes to the
// drive at the same time, and the Stop is sent again as the start's call returns (the
// device then records the Stop of that move). A start that comes while a Stop or Abort
// is on its way (`stops_in_flight` > 0: stop_now in device_lifecycle.cpp) is refused, so
// that a command that was starting motion as the Stop went out moves nothing. Every Drive
// function is passed on: one added to Drive must be added here.
class StopFirstDrive final : public Drive {
 public:
  StopFirstDrive(std::unique_ptr<Drive> inner, const std::atomic<int>& stops_in_flight)
      : inner_(std::move(inner)), stops_in_flight_(stops_in_flight) {}

  std::string describe() const override { return inner_->describe(); }
  DriveResult configure(const config::HexapodConfig& config) override { return inner_->configure(config); }
  DriveResult activate() override { return inner_->activate(); }
  DriveResult deactivate() override { return inner_->deactivate(); }
  DriveResult read(LegReadings& out) override { return inner_->read(out); }
  DriveResult execute(const motion::MovePlan& plan) override {
    return start([&] { return inner_->execute(plan); });
  }
  DriveResult move_legs(const LegVector& target_deltas, double speed, double acceleration) override {
    return start([&] { return inner_->move_legs(target_deltas, speed, acceleration); });
  }
  DriveResult jog(const LegVector& speeds) override {
    return start([&] { return inner_->jog(speeds); });
  }
  DriveResult find_index(const std::array<bool, 6>& legs, double speed) override {
    return start([&] { return inner_->find_index(legs, speed); });
  }
  DriveResult define_position(const LegVector& deltas) override { return inner_->define_position(deltas); }
  DriveResult arm_triggers(const TriggerPlan& triggers) override { return inner_->arm_triggers(triggers); }
  bool has_trigger_output() const override { return inner_->has_trigger_output(); }
  DriveResult fired_triggers(std::vector<double>& edges) override { return inner_->fired_triggers(edges); }
  DriveResult stop() override { return halt(false); }
  DriveResult abort() override { return halt(true); }
  void declare_rows(DeviceSchema& schema, const DriveRowContext& device) override {
    inner_->declare_rows(schema, device);
  }
  bool positions_known() const override { return inner_->positions_known(); }
  DriveResult set_positions_known(bool known) override { return inner_->set_positions_known(known); }

 private:
  enum : unsigned { kStopCame = 1, kAbortCame = 2 };

  // A Stop or Abort never waits for the gate (a start holds it for as long as a frozen
  // controller or a reconnection keeps its drive call): it goes to the drive at once,
  // and a start it overlapped is stopped again as that start's call returns.
  DriveResult halt(bool abort) {
    {
      std::lock_guard book(book_);
      ++halting_;
      if (starting_) came_while_starting_ |= abort ? kAbortCame : kStopCame;
    }
    const DriveResult r = abort ? inner_->abort() : inner_->stop();
    std::lock_guard book(book_);
    --halting_;
    return r;
  }

  template <class Start>
  DriveResult start(Start&& begin) {
    const DriveResult refused{DriveStatus::rejected, "not started: a Stop or Abort came first"};
    std::lock_guard gate(gate_);
    {
      std::lock_guard book(book_);
      if (stops_in_flight_.load() > 0 || halting_ > 0) return refused;
      starting_ = true;
      came_while_starting_ = 0;
    }
    const DriveResult begun = begin();
    unsigned came = 0;
    {
      std::lock_guard book(book_);
      starting_ = false;
      came = came_while_starting_;
    }
    // The Stop may have reached the controller before the start: it is sent again after it.
    if (came != 0) (void)((came & kAbortCame) ? inner_->abort() : inner_->stop());
    return begun;
  }

  std::unique_ptr<Drive> inner_;
  const std::atomic<int>& stops_in_flight_;
  std::mutex gate_;  // one motion start at a time; held across its drive call
  std::mutex book_;  // the three below; never held across a drive call
  bool starting_ = false;             // a start is in its drive call
  int halting_ = 0;                   // Stops and Aborts in their drive call
  unsigned came_while_starting_ = 0;  // kStopCame | kAbortCame: what came during that start
};

}  // namespace hexapod::dev
