#pragma once
// The simulator behind a slow controller, for the tests of what waits behind what: the
// calls named slow, made from one thread (`slow_thread_`, the mover's), sleep `delay`
// first, as GalilDrive's do while the worker's read of a frozen controller, or a
// reconnection, holds its lock: positions_known() (the device asks it under its mutex),
// execute() (a motion start), configure() (Init: one connection attempt). Every other
// call passes straight through; stop() and abort() note when they came.
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <thread>

#include "device_test_support.hpp"

namespace hexapod::test {

class SlowDrive final : public dev::Drive {
 public:
  using Clock = std::chrono::steady_clock;
  struct Slow {
    bool positions_known = false;
    bool execute = false;
    bool configure = false;
  };
  SlowDrive(std::unique_ptr<dev::SimDrive> inner, std::chrono::milliseconds delay, Slow slow)
      : inner_(std::move(inner)), delay_(delay), slow_(slow) {}

  std::string describe() const override { return "slow: " + inner_->describe(); }
  dev::DriveResult configure(const config::HexapodConfig& config) override {
    if (slow_.configure) wait(configuring_slowly_);
    return inner_->configure(config);
  }
  dev::DriveResult activate() override { return inner_->activate(); }
  dev::DriveResult deactivate() override { return inner_->deactivate(); }
  dev::DriveResult read(dev::LegReadings& out) override { return inner_->read(out); }
  dev::DriveResult execute(const motion::MovePlan& plan) override {
    if (slow_.execute) wait(starting_slowly_);
    const dev::DriveResult r = inner_->execute(plan);
    executed_at_ = Clock::now().time_since_epoch().count();
    return r;
  }
  dev::DriveResult move_legs(const dev::LegVector& deltas, double speed, double acceleration) override {
    return inner_->move_legs(deltas, speed, acceleration);
  }
  dev::DriveResult jog(const dev::LegVector& speeds) override { return inner_->jog(speeds); }
  dev::DriveResult find_index(const std::array<bool, 6>& legs, double speed) override {
    return inner_->find_index(legs, speed);
  }
  dev::DriveResult define_position(const dev::LegVector& deltas) override { return inner_->define_position(deltas); }
  dev::DriveResult stop() override {
    note_stop();
    return inner_->stop();
  }
  dev::DriveResult abort() override {
    note_stop();
    return inner_->abort();
  }
  void declare_rows(dev::DeviceSchema& schema, const dev::DriveRowContext& device) override {
    inner_->declare_rows(schema, device);
  }
  bool positions_known() const override {
    if (slow_.positions_known) wait(answering_slowly_);
    return inner_->positions_known();
  }
  dev::DriveResult set_positions_known(bool known) override { return inner_->set_positions_known(known); }

  std::atomic<std::thread::id> slow_thread_{};
  mutable std::atomic<bool> answering_slowly_{false};  // positions_known() was slow once
  std::atomic<bool> starting_slowly_{false};           // execute() was
  std::atomic<bool> configuring_slowly_{false};        // configure() was
  std::atomic<Clock::rep> first_stop_at_{0};           // Clock ticks; 0: none yet
  std::atomic<Clock::rep> last_stop_at_{0};
  std::atomic<Clock::rep> executed_at_{0};  // the last execute() returned

 private:
  void wait(std::atomic<bool>& flag) const {
    if (slow_thread_ != std::this_thread::get_id()) return;
    flag = true;
    std::this_thread::sleep_for(delay_);
  }
  void note_stop() {
    Clock::rep none = 0;
    const Clock::rep now = Clock::now().time_since_epoch().count();
    first_stop_at_.compare_exchange_strong(none, now);
    last_stop_at_ = now;
  }
  std::unique_ptr<dev::SimDrive> inner_;
  std::chrono::milliseconds delay_;
  Slow slow_;
};

// The plant's true z (mm), as the simulator's `sim_true_position` reads it.
inline double true_z(dev::HexapodDevice& device) {
  const auto r = device.read("sim_true_position");
  EXPECT_TRUE(r.ok());
  return r.ok() ? r.value().value[2].get<double>() : std::nan("");
}

}  // namespace hexapod::test
