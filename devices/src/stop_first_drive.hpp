#pragma once
// A drive wrapper that orders motion starts behind Stops and Aborts.
#include <atomic>
#include <memory>
#include <mutex>

#include "hexapod/devices/drive.hpp"

namespace hexapod::dev {

// The drive as the device and its supervisor use it: no motion start overtakes a Stop
// or Abort. A start already on its way to the controller finishes first (the stop is
// sent after it and stops it); one that comes while a Stop or Abort command is on its
// way (`stops_in_flight` > 0: stop_now in device_lifecycle.cpp) is refused, so that a
// command that was starting motion as the Stop went out moves nothing. Every Drive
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
  DriveResult stop() override {
    std::lock_guard gate(gate_);
    return inner_->stop();
  }
  DriveResult abort() override {
    std::lock_guard gate(gate_);
    return inner_->abort();
  }
  void declare_rows(DeviceSchema& schema, const DriveRowContext& device) override {
    inner_->declare_rows(schema, device);
  }
  bool positions_known() const override { return inner_->positions_known(); }
  DriveResult set_positions_known(bool known) override { return inner_->set_positions_known(known); }

 private:
  template <class Start>
  DriveResult start(Start&& begin) {
    std::lock_guard gate(gate_);
    if (stops_in_flight_.load() > 0)
      return {DriveStatus::rejected, "not started: a Stop or Abort came first"};
    return begin();
  }

  std::unique_ptr<Drive> inner_;
  const std::atomic<int>& stops_in_flight_;
  std::mutex gate_;  // orders motion starts and stops; held across the drive's call
};

}  // namespace hexapod::dev
