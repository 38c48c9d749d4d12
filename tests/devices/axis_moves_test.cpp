// The edges of per-axis writes (issue 26, devices/src/axis_moves.hpp): a Stop inside the
// merge window, deferred targets that a Stop drops and that frames cannot reinterpret,
// a deferred move that cannot start, writes during motion that is not a straight move,
// and a retarget to the target a move has already. The main paths (merged lines,
// retargets, defer, qualities) are in per_axis_writes_test.cpp.
#include <gtest/gtest.h>

#include <thread>

#include "device_test_support.hpp"

namespace hexapod::dev {
namespace {

using test::SimDevice;

double true_axis(SimDevice& sim, int a) {
  auto r = sim.device->read("sim_true_position");
  EXPECT_TRUE(r.ok());
  return r.ok() ? r.value().value[a].get<double>() : std::nan("");
}

long supervisor_count(SimDevice& sim, const std::string& counter) {
  return sim.device->read("diagnostics").value().value["supervisor"][counter].get<long>();
}

TEST(AxisMoves, AStopInsideTheMergeWindowMeansTheMoveNeverStarts) {
  SimDevice sim;
  const double z0 = true_axis(sim, 2);
  const long moves = supervisor_count(sim, "moves");
  ASSERT_TRUE(sim.device->write("z", 1.0).ok());
  EXPECT_EQ(sim.device->state(), DevState::MOVING);  // at once: a poll never sees ON before the move
  auto stopped = sim.device->command("Stop", nullptr);
  ASSERT_TRUE(stopped.ok()) << stopped.error().desc;
  EXPECT_EQ(stopped.value().get<std::string>(), "stopped before the move began: nothing moved");
  EXPECT_EQ(sim.device->state(), DevState::ON) << sim.device->status();
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // 20 windows
  EXPECT_EQ(supervisor_count(sim, "moves"), moves);
  EXPECT_NEAR(true_axis(sim, 2), z0, 1e-6) << "z moved after the Stop";
  EXPECT_NEAR(sim.device->read("z").value().w_value.get<double>(), 0.0, 2e-3) << "the set point stayed";
}

TEST(AxisMoves, ADeferredTargetHoldsTheFramesAndAStopDropsIt) {
  SimDevice sim;
  const Json set_point = sim.device->read("position").value().w_value;
  ASSERT_TRUE(sim.device->write("defer", true).ok());
  ASSERT_TRUE(sim.device->write("x", 0.2).ok());
  EXPECT_EQ(sim.device->state(), DevState::ON);
  EXPECT_NEAR(sim.device->read("pending_target").value().value[0].get<double>(), 0.2, 1e-9);
  // The pending target was written in these frames: another frame would move it elsewhere.
  const Status framed = sim.device->write("user_frame", Json::array({0, 0, 1, 0, 0, 0}));
  ASSERT_FALSE(framed.ok());
  EXPECT_EQ(framed.error().reason, reason::kNotAllowed);
  EXPECT_NE(framed.error().desc.find("deferred target is pending"), std::string::npos) << framed.error().desc;
  ASSERT_TRUE(sim.device->command("Stop", nullptr).ok());
  EXPECT_EQ(sim.device->read("pending_target").value().value, set_point) << "Stop drops the deferred target";
  const long moves = supervisor_count(sim, "moves");
  ASSERT_TRUE(sim.device->write("defer", false).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(sim.device->state(), DevState::ON);
  EXPECT_EQ(supervisor_count(sim, "moves"), moves) << "nothing was pending: nothing moves";
}

TEST(AxisMoves, ADeferredMoveThatCannotStartKeepsDeferAndItsTarget) {
  SimDevice sim;
  ASSERT_TRUE(sim.device->write("defer", true).ok());
  ASSERT_TRUE(sim.device->write("x", 0.5).ok());
  // Limits of the user's own, set after the write, exclude the deferred target.
  ASSERT_TRUE(sim.device->write("user_limits", Json{{"x", {-0.1, 0.1}}}).ok());
  const Status off = sim.device->write("defer", false);
  ASSERT_FALSE(off.ok());
  EXPECT_EQ(off.error().reason, reason::kOutOfRange);
  EXPECT_NE(off.error().desc.find("user limit"), std::string::npos) << off.error().desc;
  EXPECT_NE(off.error().desc.find("defer stays on"), std::string::npos) << off.error().desc;
  EXPECT_TRUE(sim.device->read("defer").value().value.get<bool>());
  EXPECT_NEAR(sim.device->read("pending_target").value().value[0].get<double>(), 0.5, 1e-9);
  EXPECT_EQ(sim.device->state(), DevState::ON);
  EXPECT_NEAR(true_axis(sim, 0), 0.0, 1e-3) << "nothing moved";
}

TEST(AxisMoves, WritesDuringATrajectoryAreRefusedAndItRunsOn) {
  SimDevice sim(5.0);
  auto started = sim.device->command(
      "Trajectory", Json{{"points", Json::array({Json{{"z", 0.5}}, Json{{"z", 1.0}}})}, {"speed", 0.5}});
  ASSERT_TRUE(started.ok()) << started.error().desc;
  const Status w = sim.device->write("x", 0.1);
  ASSERT_FALSE(w.ok());
  EXPECT_EQ(w.error().reason, reason::kNotAllowed);
  auto moved = sim.device->command("MoveTo", Json{{"x", 0.1}});
  ASSERT_FALSE(moved.ok());
  EXPECT_EQ(moved.error().reason, reason::kNotAllowed);
  ASSERT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  EXPECT_NEAR(sim.read_number("z"), 1.0, 2e-3);
  EXPECT_NEAR(sim.read_number("x"), 0.0, 2e-3);
}

TEST(AxisMoves, TheTargetAMoveHasAlreadyChangesNothing) {
  SimDevice sim(5.0);
  ASSERT_TRUE(sim.device->command("MoveTo", Json{{"z", 1.0}}).ok());
  auto again = sim.device->command("MoveTo", Json{{"z", 1.0}});
  ASSERT_TRUE(again.ok()) << again.error().desc;
  EXPECT_FALSE(again.value()["moved"].get<bool>());
  EXPECT_NE(again.value()["message"].get<std::string>().find("already the target"), std::string::npos)
      << again.value().dump();
  ASSERT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  EXPECT_EQ(sim.device->read("move").value().value["retargets"], 0) << sim.device->read("move").value().value.dump();
  EXPECT_NEAR(sim.read_number("z"), 1.0, 2e-3);
}

}  // namespace
}  // namespace hexapod::dev
