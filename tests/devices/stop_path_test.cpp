// A Stop or Abort tells the drive at once, even while another command holds the device
// across a call to a slow controller (issue 24, item 2: Stop and Abort never wait for
// another command), and the motion that command was about to start does not begin.
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "device_test_support.hpp"

namespace hexapod::test {
namespace {

using dev::DevState;
using dev::DriveResult;
using Clock = std::chrono::steady_clock;

// The simulator behind a slow controller: positions_known() asked from one thread (the
// mover's) sleeps `delay` first, as GalilDrive's waits for its link while the worker's
// read of a frozen controller holds it. Every other call passes straight through;
// stop() and abort() note when they came.
class SlowAnswerDrive final : public dev::Drive {
 public:
  SlowAnswerDrive(std::unique_ptr<dev::SimDrive> inner, std::chrono::milliseconds delay)
      : inner_(std::move(inner)), delay_(delay) {}

  std::string describe() const override { return "slow: " + inner_->describe(); }
  DriveResult configure(const config::HexapodConfig& config) override { return inner_->configure(config); }
  DriveResult activate() override { return inner_->activate(); }
  DriveResult deactivate() override { return inner_->deactivate(); }
  DriveResult read(dev::LegReadings& out) override { return inner_->read(out); }
  DriveResult execute(const motion::MovePlan& plan) override { return inner_->execute(plan); }
  DriveResult move_legs(const dev::LegVector& deltas, double speed, double acceleration) override {
    return inner_->move_legs(deltas, speed, acceleration);
  }
  DriveResult jog(const dev::LegVector& speeds) override { return inner_->jog(speeds); }
  DriveResult find_index(const std::array<bool, 6>& legs, double speed) override { return inner_->find_index(legs, speed); }
  DriveResult define_position(const dev::LegVector& deltas) override { return inner_->define_position(deltas); }
  DriveResult stop() override {
    note_stop();
    return inner_->stop();
  }
  DriveResult abort() override {
    note_stop();
    return inner_->abort();
  }
  void declare_rows(dev::DeviceSchema& schema, const dev::DriveRowContext& device) override {
    inner_->declare_rows(schema, device);
  }
  bool positions_known() const override {
    if (slow_thread_ == std::this_thread::get_id()) {
      answering_slowly_ = true;
      std::this_thread::sleep_for(delay_);
    }
    return inner_->positions_known();
  }
  DriveResult set_positions_known(bool known) override { return inner_->set_positions_known(known); }

  std::atomic<std::thread::id> slow_thread_{};
  mutable std::atomic<bool> answering_slowly_{false};
  std::atomic<Clock::rep> first_stop_at_{0};  // Clock ticks; 0: none yet

 private:
  void note_stop() {
    Clock::rep none = 0;
    first_stop_at_.compare_exchange_strong(none, Clock::now().time_since_epoch().count());
  }
  std::unique_ptr<dev::SimDrive> inner_;
  std::chrono::milliseconds delay_;
};

double true_z(dev::HexapodDevice& device) {
  const auto r = device.read("sim_true_position");
  EXPECT_TRUE(r.ok());
  return r.ok() ? r.value().value[2].get<double>() : std::nan("");
}

TEST(StopPath, AStopReachesTheDriveWhileAnotherCommandHoldsTheDevice) {
  for (const char* how : {"Stop", "Abort"}) {
    SCOPED_TRACE(how);
    dev::SimDriveSpec spec;
    spec.start_homed = true;
    auto slow = std::make_unique<SlowAnswerDrive>(std::make_unique<dev::SimDrive>(m3(), spec),
                                                  std::chrono::milliseconds(800));
    SlowAnswerDrive& drive = *slow;
    auto device = std::make_shared<dev::HexapodDevice>(m3(), std::move(slow), dev::HexapodDeviceOptions{});
    ASSERT_TRUE(device->start().ok()) << device->status();
    const double z_before = true_z(*device);

    // MoveTo holds the device while it asks the slow drive whether it is homed. A whole
    // pose: it starts at once on the caller's thread (a partial one waits for companions).
    dev::Result<dev::Json> moved = dev::Json(nullptr);
    std::thread mover([&] {
      drive.slow_thread_ = std::this_thread::get_id();
      moved = device->command("MoveTo", dev::Json::array({0, 0, 0.5, 0, 0, 0}));
    });
    const auto asked_by = Clock::now() + std::chrono::seconds(5);
    while (!drive.answering_slowly_ && Clock::now() < asked_by) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    ASSERT_TRUE(drive.answering_slowly_) << "MoveTo never asked the drive";
    std::this_thread::sleep_for(std::chrono::milliseconds(50));

    const auto sent = Clock::now();
    const auto stopped = device->command(how, nullptr);
    mover.join();
    ASSERT_NE(drive.first_stop_at_.load(), 0);
    const double to_drive_s =
        std::chrono::duration<double>(Clock::time_point(Clock::duration(drive.first_stop_at_.load())) - sent).count();
    EXPECT_LT(to_drive_s, 0.1) << how << " waited for the command holding the device";
    EXPECT_TRUE(stopped.ok()) << stopped.error().desc;
    // The move was under way when the Stop was sent, and had not begun: it never does.
    ASSERT_FALSE(moved.ok()) << "the move began after the " << how;
    EXPECT_NE(moved.error().desc.find("a Stop or Abort came first"), std::string::npos) << moved.error().desc;

    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    EXPECT_EQ(device->state(), DevState::ON) << device->status();
    EXPECT_NEAR(true_z(*device), z_before, 1e-4) << "z moved after the " << how;
    device->shutdown();
  }
}

}  // namespace
}  // namespace hexapod::test
