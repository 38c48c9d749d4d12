// A Stop or Abort tells the drive at once, even while another command holds the device
// across a call to a slow controller (issue 24, item 2: Stop and Abort never wait for
// another command), and the motion that command was about to start does not begin.
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "slow_drive.hpp"

namespace hexapod::test {
namespace {

using dev::DevState;
using Clock = std::chrono::steady_clock;

TEST(StopPath, AStopReachesTheDriveWhileAnotherCommandHoldsTheDevice) {
  for (const char* how : {"Stop", "Abort"}) {
    SCOPED_TRACE(how);
    dev::SimDriveSpec spec;
    spec.start_homed = true;
    auto slow = std::make_unique<SlowDrive>(std::make_unique<dev::SimDrive>(m3(), spec), std::chrono::milliseconds(800),
                                            SlowDrive::Slow{.positions_known = true});
    SlowDrive& drive = *slow;
    auto device = std::make_shared<dev::HexapodDevice>(m3(), std::move(slow), dev::HexapodDeviceOptions{});
    ASSERT_TRUE(device->start().ok()) << device->status();
    const double z_before = true_z(*device);

    // MoveTo holds the device while it asks the slow drive whether it is homed.
    dev::Result<dev::Json> moved = dev::Json(nullptr);
    std::thread mover([&] {
      drive.slow_thread_ = std::this_thread::get_id();
      moved = device->command("MoveTo", dev::Json{{"z", 0.5}});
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
