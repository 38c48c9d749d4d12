// The device's threads and locks (issue 25, docs/architecture.md "Lock order"): the
// worker's wake-up at shutdown, the update listener and observers called by the worker,
// and a Stop that reaches the drive while a motion start is held inside it.
#include <gtest/gtest.h>

#include <dlfcn.h>
#include <pthread.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <future>
#include <thread>

#include "slow_drive.hpp"

namespace hexapod::test {
namespace {

using Clock = std::chrono::steady_clock;
using dev::DevState;

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Armed by a test: the next timed condition wait (a std::condition_variable's wait_until
// on the steady clock, which is pthread_cond_clockwait) pauses this long before it
// waits, its mutex held, as if the thread were descheduled between its last check and
// its wait. Only the device's worker waits so in these tests.
std::atomic<int> g_pause_next_wait_ms{0};
std::atomic<bool> g_wait_paused{false};  // the armed wait has begun its pause

}  // namespace
}  // namespace hexapod::test

// Interposed on glibc's (this executable's definition is the one its code and the
// devices library, linked statically into it, call); the real one is the next in line.
extern "C" int pthread_cond_clockwait(pthread_cond_t* cond, pthread_mutex_t* mutex, clockid_t clock,
                                      const struct timespec* abstime) {
  using Real = int (*)(pthread_cond_t*, pthread_mutex_t*, clockid_t, const struct timespec*);
  static const Real real = reinterpret_cast<Real>(dlsym(RTLD_NEXT, "pthread_cond_clockwait"));
  if (const int pause_ms = hexapod::test::g_pause_next_wait_ms.exchange(0); pause_ms > 0) {
    hexapod::test::g_wait_paused = true;
    std::this_thread::sleep_for(std::chrono::milliseconds(pause_ms));
  }
  return real(cond, mutex, clock, abstime);
}

namespace hexapod::test {
namespace {

// A device that deadlocked its worker cannot be shut down (the join would hang): it is
// kept, unjoined, until the process ends, so that the failure is reported, not a hang.
void keep_until_exit(std::shared_ptr<dev::HexapodDevice> device) {
  static auto* kept = new std::vector<std::shared_ptr<dev::HexapodDevice>>();
  kept->push_back(std::move(device));
}

dev::HexapodDeviceOptions at_rate(double hz) {
  dev::HexapodDeviceOptions options;
  options.estimate_rate_hz = hz;
  return options;
}

TEST(DeviceThreading, ShutdownWakesAWorkerThatIsAboutToWait) {
  // At 1 Hz the worker sleeps up to a second between estimates. shutdown() cleared
  // `running` and woke it without its wake mutex: a wake-up that came after the worker
  // had checked `running` and before it waited was lost, and shutdown waited out the
  // period. The worker is held in that window for 100 ms: shutdown must end then.
  g_wait_paused = false;
  g_pause_next_wait_ms = 100;
  SimDevice sim(20.0, true, {}, "", at_rate(1));
  const auto paused_by = Clock::now() + std::chrono::seconds(2);
  while (!g_wait_paused && Clock::now() < paused_by) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ASSERT_TRUE(g_wait_paused) << "the worker's wait was not intercepted";
  const auto asked = Clock::now();
  sim.device->shutdown();
  const double shutdown_s = seconds_since(asked);
  std::printf("shutdown with the worker about to wait (1 Hz): %.3f s\n", shutdown_s);
  EXPECT_LT(shutdown_s, 0.5) << "the worker slept out its estimate period: shutdown's wake-up was lost";
}

TEST(DeviceThreading, AnObserverMayAddAnObserverOrSetTheListener) {
  // The worker called observers with the listener mutex held: an observer that called
  // add_update_observer or set_update_listener deadlocked the worker (no more readings,
  // no supervision).
  SimDevice sim(20.0, true, {}, "", at_rate(200));
  std::atomic<int> listener_calls{0};
  std::atomic<bool> added{false};
  std::promise<void> done;
  ASSERT_TRUE(sim.device->add_update_observer([&] {
    if (added.exchange(true)) return;
    sim.device->add_update_observer([] {});
    sim.device->set_update_listener([&] { ++listener_calls; });
    done.set_value();
  }));
  const bool returned = done.get_future().wait_for(std::chrono::seconds(2)) == std::future_status::ready;
  if (!returned) keep_until_exit(sim.device);
  ASSERT_TRUE(returned) << "the observer's call back into the device never returned: the worker is deadlocked";
  const auto called_by = Clock::now() + std::chrono::seconds(2);
  while (listener_calls.load() == 0 && Clock::now() < called_by)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_GT(listener_calls.load(), 0) << "the listener the observer set is not called";
  const double z = sim.read_number("z");
  EXPECT_TRUE(std::isfinite(z));
  sim.device->shutdown();
}

TEST(DeviceThreading, AnObserverThatReadsTheDeviceDoesNotBlockIt) {
  // Refutation: observers run without the device mutex, so one that reads the device
  // (as the Tango event thread does) waits for nothing and blocks nothing.
  SimDevice sim(20.0, true, {}, "", at_rate(200));
  std::atomic<int> reads{0};
  ASSERT_TRUE(sim.device->add_update_observer([&] {
    if (sim.device->read("z").ok()) ++reads;
  }));
  const auto by = Clock::now() + std::chrono::seconds(2);
  while (reads.load() < 5 && Clock::now() < by) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_GE(reads.load(), 5);
  EXPECT_TRUE(sim.device->command("MoveTo", dev::Json{{"z", 0.2}}).ok());
  EXPECT_EQ(sim.wait_idle(std::chrono::seconds(20)), DevState::ON) << sim.device->status();
  sim.device->shutdown();
}

TEST(DeviceThreading, AReplacedListenerIsNoLongerRunningWhenTheReplacementReturns) {
  // The worker took a copy of the listener and called it after releasing the listener
  // mutex: set_update_listener returned while the old listener still ran (and it could
  // be called once more after), so its owner could not safely free what it uses.
  SimDevice sim(20.0, true, {}, "", at_rate(200));
  std::atomic<bool> old_running{false};
  std::atomic<bool> replaced{false};
  std::atomic<int> old_calls_after{0};
  std::atomic<int> new_calls{0};
  sim.device->set_update_listener([&] {
    old_running = true;
    if (replaced) ++old_calls_after;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // a slow listener
    old_running = false;
  });
  const auto running_by = Clock::now() + std::chrono::seconds(2);
  while (!old_running && Clock::now() < running_by) std::this_thread::sleep_for(std::chrono::microseconds(200));
  ASSERT_TRUE(old_running) << "the listener was never called";
  sim.device->set_update_listener([&] { ++new_calls; });
  const bool still_running = old_running.load();
  replaced = true;
  EXPECT_FALSE(still_running) << "set_update_listener returned while the old listener still ran";
  const auto called_by = Clock::now() + std::chrono::seconds(2);
  while (new_calls.load() == 0 && Clock::now() < called_by) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_GT(new_calls.load(), 0);
  EXPECT_EQ(old_calls_after.load(), 0) << "the old listener was called after it was replaced";
  sim.device->shutdown();
}

TEST(DeviceThreading, AStopReachesTheDriveWhileAMotionStartIsHeldInsideIt) {
  // The device's drive wrapper (StopFirstDrive) held its gate across a motion start's
  // drive call, and a Stop took the same gate: a Stop queued behind a start that waited
  // for a frozen controller or a reconnection. Now the Stop goes to the drive at once,
  // and the Stop is sent again once the start's call returns.
  for (const char* how : {"Stop", "Abort"}) {
    SCOPED_TRACE(how);
    dev::SimDriveSpec spec;
    spec.start_homed = true;
    spec.time_scale = 1;
    auto slow =
        std::make_unique<SlowDrive>(std::make_unique<dev::SimDrive>(m3(), spec), std::chrono::milliseconds(800),
                                  SlowDrive::Slow{.execute = true, .configure = true});
    SlowDrive& drive = *slow;
    auto device = std::make_shared<dev::HexapodDevice>(m3(), std::move(slow), dev::HexapodDeviceOptions{});
    ASSERT_TRUE(device->start().ok()) << device->status();
    const double z_before = true_z(*device);

    dev::Result<dev::Json> moved = dev::Json(nullptr);
    std::thread mover([&] {
      drive.slow_thread_ = std::this_thread::get_id();
      moved = device->command("MoveTo", dev::Json{{"z", 2.0}});
    });
    const auto started_by = Clock::now() + std::chrono::seconds(5);
    while (!drive.starting_slowly_ && Clock::now() < started_by)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    ASSERT_TRUE(drive.starting_slowly_) << "MoveTo never started its plan";
    std::this_thread::sleep_for(std::chrono::milliseconds(50));

    const auto sent = Clock::now();
    const auto stopped = device->command(how, nullptr);
    mover.join();
    ASSERT_NE(drive.first_stop_at_.load(), 0);
    const double to_drive_s =
        std::chrono::duration<double>(Clock::time_point(Clock::duration(drive.first_stop_at_.load())) - sent).count();
    std::printf("%s reached the drive %.4f s after it was sent, a start held in the drive\n", how, to_drive_s);
    EXPECT_LT(to_drive_s, 0.1) << how << " waited behind the motion start held in the drive";
    EXPECT_TRUE(stopped.ok()) << stopped.error().desc;
    // The start was on its way before the Stop: it went out, and the Stop followed it
    // (it may have reached the drive first): the move to z = 2 mm stops at once.
    EXPECT_TRUE(moved.ok()) << moved.error().desc;
    EXPECT_GE(drive.last_stop_at_.load(), drive.executed_at_.load()) << "no " << how << " after the start went out";
    const auto rest_by = Clock::now() + std::chrono::seconds(10);
    while (device->state() == DevState::MOVING && Clock::now() < rest_by)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    EXPECT_EQ(device->state(), DevState::ON) << device->status();
    const double z_rest = true_z(*device);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    EXPECT_NEAR(true_z(*device), z_rest, 1e-4) << "z still moves after the " << how;
    EXPECT_NEAR(z_rest, z_before, 0.05) << "z moved on after the " << how;
    device->shutdown();
  }
}

TEST(DeviceThreading, InitLetsGoOfTheDeviceMutexWhileItsDriveReconnects) {
  // Init held the device mutex through its drive calls: against a frozen controller
  // every read of the device (Tango's, the worker's supervision) waited out Init's
  // connection attempt (1 s). Now the device is INIT meanwhile, answering reads at once
  // and refusing commands, and Init decides the state once its drive has answered.
  dev::SimDriveSpec spec;
  spec.start_homed = true;
  auto slow = std::make_unique<SlowDrive>(std::make_unique<dev::SimDrive>(m3(), spec), std::chrono::milliseconds(800),
                                  SlowDrive::Slow{.execute = true, .configure = true});
  SlowDrive& drive = *slow;
  auto device = std::make_shared<dev::HexapodDevice>(m3(), std::move(slow), dev::HexapodDeviceOptions{});
  ASSERT_TRUE(device->start().ok()) << device->status();
  dev::Result<dev::Json> init = dev::Json(nullptr);
  std::thread initialiser([&] {
    drive.slow_thread_ = std::this_thread::get_id();
    init = device->command("Init", nullptr);
  });
  const auto begun_by = Clock::now() + std::chrono::seconds(5);
  while (!drive.configuring_slowly_ && Clock::now() < begun_by) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  ASSERT_TRUE(drive.configuring_slowly_) << "Init never configured the drive";
  double slowest = 0;
  std::string state_meanwhile;
  for (int i = 0; i < 20; ++i) {
    const auto asked = Clock::now();
    const auto x = device->read("x");
    const auto state = device->read("State");
    slowest = std::max(slowest, std::chrono::duration<double>(Clock::now() - asked).count());
    ASSERT_TRUE(x.ok() && state.ok());
    if (i == 0) state_meanwhile = state.value().value.get<std::string>();
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const auto refused = device->command("MoveTo", dev::Json{{"z", 1.0}});
  initialiser.join();
  std::printf("reads during Init's drive calls took at most %.4f s; the state then: %s\n", slowest,
              state_meanwhile.c_str());
  EXPECT_LT(slowest, 0.2) << "a read waited behind Init's drive calls";
  EXPECT_EQ(state_meanwhile, "INIT");
  ASSERT_FALSE(refused.ok()) << "a move was accepted while Init was configuring the drive";
  EXPECT_NE(refused.error().desc.find("initialising"), std::string::npos) << refused.error().desc;
  EXPECT_TRUE(init.ok()) << init.error().desc;
  EXPECT_EQ(device->state(), DevState::ON) << device->status();
  device->shutdown();
}

}  // namespace
}  // namespace hexapod::test
