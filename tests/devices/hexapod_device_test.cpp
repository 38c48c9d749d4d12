#include "hexapod/devices/hexapod_device.hpp"

#include <gtest/gtest.h>

#include "device_test_support.hpp"
#include "hexapod/kinematics/inverse.hpp"

namespace hexapod::dev {
namespace {

using test::SimDevice;

// Static thresholds of the thesis (m3.json): 1 um; 1, 0.5, 0.5 urad.
constexpr double kLinearStatic = 1e-3;         // mm
constexpr double kAngularStaticDeg = 0.5e-6 * 180 / 3.14159265358979;  // deg, the tightest

TEST(HexapodDevice, StartsOnAtHomeWhenTheSimulatorStartsHomed) {
  SimDevice sim;
  EXPECT_EQ(sim.device->state(), DevState::ON);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  for (const char* axis : {"x", "y", "z", "theta", "phi", "psi"})
    EXPECT_NEAR(sim.read_number(axis), 0.0, 1e-3) << axis;
  EXPECT_EQ(sim.device->read("homed").value().value, true);
}

TEST(HexapodDevice, WriteZMovesThePlatformThereWithinTheStaticThresholds) {
  SimDevice sim;
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ASSERT_TRUE(sim.device->write("z", 0.2).ok());
  EXPECT_EQ(sim.device->state(), DevState::MOVING);
  EXPECT_EQ(sim.device->read("z").value().quality, Quality::CHANGING);
  ASSERT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  EXPECT_NEAR(sim.read_number("z"), 0.2, kLinearStatic);
  EXPECT_NEAR(sim.read_number("x"), 0.0, kLinearStatic);
  EXPECT_NEAR(sim.read_number("psi"), 0.0, kAngularStaticDeg);
  // The estimate agrees with the plant's truth within the resolution (1 um).
  const Json truth = sim.device->read("sim_true_position").value().value;
  const Json estimate = sim.device->read("position").value().value;
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(truth[a].get<double>(), estimate[a].get<double>(), 1e-3) << a;
  EXPECT_EQ(sim.device->read("z").value().w_value, 0.2);
}

TEST(HexapodDevice, MoveToAnySubsetOfAxesHoldsTheOthersAtTheirSetValues) {
  SimDevice sim;
  auto r = sim.device->command("MoveTo", Json{{"x", 0.3}, {"psi", 0.05}});
  ASSERT_TRUE(r.ok()) << r.error().desc;
  ASSERT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  r = sim.device->command("MoveTo", Json{{"z", -0.1}});
  ASSERT_TRUE(r.ok()) << r.error().desc;
  ASSERT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  EXPECT_NEAR(sim.read_number("x"), 0.3, kLinearStatic);
  EXPECT_NEAR(sim.read_number("z"), -0.1, kLinearStatic);
  EXPECT_NEAR(sim.read_number("psi"), 0.05, kAngularStaticDeg);
}

TEST(HexapodDevice, MoveRelativeAddsToTheSetPosition) {
  SimDevice sim;
  ASSERT_TRUE(sim.device->command("MoveRelative", Json{{"y", 0.05}}).ok());
  ASSERT_EQ(sim.wait_idle(), DevState::ON);
  ASSERT_TRUE(sim.device->command("MoveRelative", Json{{"y", 0.05}}).ok());
  ASSERT_EQ(sim.wait_idle(), DevState::ON);
  EXPECT_NEAR(sim.read_number("y"), 0.1, kLinearStatic);
}

TEST(HexapodDevice, CheckMoveNamesEveryReasonAndMovesNothing) {
  SimDevice sim;
  auto r = sim.device->command("CheckMove", Json{{"z", 100}});
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r.value()["reachable"].get<bool>());
  const std::string first = r.value()["reasons"][0].get<std::string>();
  EXPECT_NE(first.find("z = 100 mm is above the maximum 40 mm"), std::string::npos) << first;
  // The combined extreme of the spec needs about +52 mm on leg 4.
  r = sim.device->command("CheckMove", Json::array({10, 5, 40, 2, 2, 2}));
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r.value()["reachable"].get<bool>());
  bool leg4 = false;
  for (const auto& reason : r.value()["reasons"]) leg4 = leg4 || reason.get<std::string>().find("leg 4") != std::string::npos;
  EXPECT_TRUE(leg4) << r.value().dump();
  EXPECT_EQ(sim.device->state(), DevState::ON);
  r = sim.device->command("CheckMove", Json{{"z", 1}});
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r.value()["reachable"].get<bool>());
  EXPECT_GT(r.value()["duration_s"].get<double>(), 1.0);
}

TEST(HexapodDevice, BadInputIsRefusedWithTheReasonAndChangesNothing) {
  SimDevice sim;
  const Json before = sim.device->read("position").value().w_value;
  auto w = sim.device->write("z", 100);
  ASSERT_FALSE(w.ok());
  EXPECT_EQ(w.error().reason, reason::kOutOfRange);
  EXPECT_NE(w.error().desc.find("z = 100 mm is above the maximum 40 mm"), std::string::npos) << w.error().desc;
  w = sim.device->write("z", std::nan(""));
  ASSERT_FALSE(w.ok());
  EXPECT_EQ(w.error().reason, reason::kInvalidValue);
  w = sim.device->write("z", "high");
  EXPECT_EQ(w.error().reason, reason::kInvalidValue);
  w = sim.device->write("nope", 1);
  EXPECT_EQ(w.error().reason, reason::kUnknownAttribute);
  w = sim.device->write("leg_lengths", Json::array({1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(w.error().reason, reason::kReadOnly);
  auto c = sim.device->command("MoveTo", Json{{"w", 1}});
  EXPECT_EQ(c.error().reason, reason::kUnknownAttribute);
  c = sim.device->command("Fly", nullptr);
  EXPECT_EQ(c.error().reason, reason::kUnknownCommand);
  w = sim.device->write("velocity", 5.0);
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.error().desc.find("above the leg limit 0.9 mm/s"), std::string::npos) << w.error().desc;
  EXPECT_EQ(sim.device->state(), DevState::ON);
  EXPECT_EQ(sim.device->read("position").value().w_value, before);
}

TEST(HexapodDevice, SettingsAreRefusedWhileMovingAxisWritesRetargetAndStopIsAccepted) {
  SimDevice sim(5.0);
  ASSERT_TRUE(sim.device->write("z", 2.0).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(30));  // past the merge window: the move runs
  // Another axis during the move: the move's new target (issue 26), not a refusal.
  auto w = sim.device->write("x", 0.1);
  ASSERT_TRUE(w.ok()) << w.error().desc;
  EXPECT_NE(sim.device->status().find("retargeting"), std::string::npos) << sim.device->status();
  EXPECT_EQ(sim.device->write("velocity", 0.5).error().reason, reason::kNotAllowed);
  EXPECT_EQ(sim.device->command("Home", nullptr).error().reason, reason::kNotAllowed);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(sim.device->command("Stop", nullptr).ok());
  ASSERT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  const double z = sim.read_number("z");
  EXPECT_GT(z, 0.01);
  EXPECT_LT(z, 1.9);
  // The platform stopped on its way to the new target: x partly there, the angles put.
  const double x = sim.read_number("x");
  EXPECT_GT(x, -2e-3);
  EXPECT_LT(x, 0.1);
  EXPECT_NEAR(sim.read_number("theta"), 0.0, 1e-4);
  // After a stop the set point is where the platform stands.
  EXPECT_NEAR(sim.device->read("z").value().w_value.get<double>(), z, 2e-3);
  EXPECT_NEAR(sim.device->read("x").value().w_value.get<double>(), x, 2e-3);
}

TEST(HexapodDevice, AbortStopsAtOnce) {
  SimDevice sim(5.0);
  ASSERT_TRUE(sim.device->write("z", 2.0).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(sim.device->command("Abort", nullptr).ok());
  ASSERT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  EXPECT_LT(sim.read_number("z"), 1.9);
}

TEST(HexapodDevice, OffRefusesMotionUntilOn) {
  SimDevice sim;
  ASSERT_TRUE(sim.device->command("Off", nullptr).ok());
  EXPECT_EQ(sim.device->state(), DevState::OFF);
  auto w = sim.device->write("z", 0.1);
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.error().desc.find("send On"), std::string::npos);
  ASSERT_TRUE(sim.device->command("On", nullptr).ok());
  EXPECT_EQ(sim.device->state(), DevState::ON);
}

TEST(HexapodDevice, PropertiesPersistAcrossARestart) {
  const std::string file = std::string(HEXAPOD_BINARY_DIR) + "/test-scratch/device_props.json";
  std::filesystem::create_directories(std::filesystem::path(file).parent_path());
  std::filesystem::remove(file);
  {
    SimDevice sim(20.0, true, {}, file);
    ASSERT_TRUE(sim.device->write("velocity", 0.6).ok());
    ASSERT_TRUE(sim.device->command("SetPivot", Json::array({0, 0, 50})).ok());
    sim.device->shutdown();
  }
  SimDevice again(20.0, true, {}, file);
  EXPECT_DOUBLE_EQ(again.read_number("velocity"), 0.6);
  EXPECT_EQ(again.device->read("pivot").value().value, Json::array({0.0, 0.0, 50.0}));
}

TEST(HexapodDevice, NotHomedRefusesMovesAndSaysHome) {
  SimDevice sim(20.0, /*start_homed=*/false);
  EXPECT_EQ(sim.device->state(), DevState::STANDBY);
  auto w = sim.device->write("z", 0.1);
  ASSERT_FALSE(w.ok());
  EXPECT_EQ(w.error().reason, reason::kNotHomed);
  EXPECT_NE(w.error().desc.find("Home"), std::string::npos);
}

}  // namespace
}  // namespace hexapod::dev
