// The closed loop on the simulator with backlash and encoder quantisation on:
// the thesis' moves end inside the static thresholds, homing from anywhere,
// limit switches, injected faults (issue 6).
#include <gtest/gtest.h>

#include "device_test_support.hpp"
#include "hexapod/kinematics/inverse.hpp"

namespace hexapod::dev {
namespace {

using test::SimDevice;

// The static thresholds of the thesis (config/m3.json), in protocol units (mm, deg).
std::array<double, 6> static_thresholds() {
  const auto& t = test::m3().static_thresholds.pose;
  return {t[0], t[1], t[2], kin::rad_to_deg(t[3]), kin::rad_to_deg(t[4]), kin::rad_to_deg(t[5])};
}

void expect_at(SimDevice& sim, const std::array<double, 6>& target, const std::string& what) {
  const auto limits = static_thresholds();
  const Json estimate = sim.device->read("position").value().value;
  const Json truth = sim.device->read("sim_true_position").value().value;
  ASSERT_TRUE(estimate.is_array()) << what;
  for (int a = 0; a < 6; ++a) {
    EXPECT_NEAR(estimate[a].get<double>(), target[a], limits[a]) << what << ": estimate, axis " << kin::kAxisNames[a];
    // The plant's truth within the thresholds too, not only the encoders' view of it.
    EXPECT_NEAR(truth[a].get<double>(), target[a], limits[a]) << what << ": truth, axis " << kin::kAxisNames[a];
  }
}

std::string move(SimDevice& sim, const std::array<double, 6>& target) {
  auto r = sim.device->command("MoveTo", Json(target));
  if (!r.ok()) return "refused: " + r.error().desc;
  const DevState s = sim.wait_idle();
  return std::string(to_string(s)) + ": " + sim.device->status();
}

struct ThesisMove {
  const char* name;
  std::array<double, 6> target;  // mm, deg
};

class ThesisMoves : public ::testing::TestWithParam<ThesisMove> {};

TEST_P(ThesisMoves, EndInsideTheStaticThresholdsAndComeBack) {
  SimDevice sim(10.0);
  const ThesisMove& m = GetParam();
  const std::string out = move(sim, m.target);
  ASSERT_EQ(out.rfind("ON", 0), 0u) << out;
  EXPECT_NE(out.find("move complete"), std::string::npos) << out;
  expect_at(sim, m.target, std::string(m.name) + " out");
  // Back home: every leg reverses, so the backlash take-up is exercised.
  const std::string back = move(sim, {0, 0, 0, 0, 0, 0});
  ASSERT_EQ(back.rfind("ON", 0), 0u) << back;
  expect_at(sim, {0, 0, 0, 0, 0, 0}, std::string(m.name) + " back");
}

INSTANTIATE_TEST_SUITE_P(
    Thesis, ThesisMoves,
    ::testing::Values(ThesisMove{"x4", {4, 0, 0, 0, 0, 0}}, ThesisMove{"y4", {0, 4, 0, 0, 0, 0}},
                      ThesisMove{"z4", {0, 0, 4, 0, 0, 0}}, ThesisMove{"theta1p5", {0, 0, 0, 1.5, 0, 0}},
                      ThesisMove{"phi1p5", {0, 0, 0, 0, 1.5, 0}}, ThesisMove{"psi1p5", {0, 0, 0, 0, 0, 1.5}},
                      ThesisMove{"small", {0.1, 0.1, 0.1, 0, 0, 0}},
                      ThesisMove{"medium", {1, 1, 1, 0.1, 0.1, 0.1}}),
    [](const auto& info) { return std::string(info.param.name); });

class Homing : public ::testing::TestWithParam<std::array<double, 6>> {};

TEST_P(Homing, FromAnyStartPoseEndsHomedAtHome) {
  SimDevice sim(100.0, /*start_homed=*/false, GetParam());
  EXPECT_EQ(sim.device->state(), DevState::STANDBY);
  EXPECT_EQ(sim.device->read("homed").value().value, false);
  auto r = sim.device->command("Home", nullptr);
  ASSERT_TRUE(r.ok()) << r.error().desc;
  // Progress is visible while it runs.
  const Json progress = sim.device->read("move").value().value;
  EXPECT_EQ(progress["phase"], "homing");
  ASSERT_EQ(sim.wait_idle(std::chrono::milliseconds(60000)), DevState::ON) << sim.device->status();
  EXPECT_EQ(sim.device->read("homed").value().value, true);
  expect_at(sim, {0, 0, 0, 0, 0, 0}, "after homing");
  // Homed means the platform can move at once.
  ASSERT_EQ(move(sim, {0, 0, 1, 0, 0, 0}).rfind("ON", 0), 0u);
}

INSTANTIATE_TEST_SUITE_P(StartPoses, Homing,
                         ::testing::Values(std::array<double, 6>{0, 0, 0, 0, 0, 0},
                                           std::array<double, 6>{3, -2, 20, 0.5, -1, 1},
                                           // leg 4 within 0.5 mm of its forward stroke end
                                           std::array<double, 6>{-5, 4.5, 38, 0.8, 1.2, -0.4}));

// A move that ends within the static threshold past an axis limit (z = 40 mm on the
// M3) must not leave the platform stuck there: the next move starts from the limit
// (found by the scan client's tests, which scan up to the limit).
TEST(AxisLimits, AMoveStartsFromAHairPastALimit) {
  SimDevice sim(100.0, true, {0, 0, 40.0005, 0, 0, 0});
  const double z = sim.read_number("z");
  ASSERT_GT(z, 40.0);
  ASSERT_LT(z - 40.0, static_thresholds()[2]);
  // Along the limit: every point of the path from the estimate would be past it.
  const std::string along = move(sim, {1, 0, 40, 0, 0, 0});
  ASSERT_EQ(along.rfind("ON", 0), 0u) << along;
  expect_at(sim, {1, 0, 40, 0, 0, 0}, "along the limit");
}

TEST(Homing, AbortWorksInEveryPhaseAndLeavesItUnhomed) {
  SimDevice sim(100.0, false);
  ASSERT_TRUE(sim.device->command("Home", nullptr).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  ASSERT_TRUE(sim.device->command("Abort", nullptr).ok());
  EXPECT_NE(sim.wait_idle(), DevState::MOVING);
  EXPECT_EQ(sim.device->read("homed").value().value, false);
  for (bool m : sim.device->estimate().legs.moving) EXPECT_FALSE(m);
}

TEST(Homing, RefusedWithABrokenSwitchWireAndSaysWhy) {
  SimDevice sim(100.0, true);
  ASSERT_TRUE(sim.device->command("InjectFault", Json{{"leg", 2}, {"fault", "reverse_wire"}}).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_EQ(sim.device->state(), DevState::FAULT);
  EXPECT_NE(sim.device->status().find("leg 2"), std::string::npos) << sim.device->status();
  EXPECT_NE(sim.device->status().find("broken wire"), std::string::npos) << sim.device->status();
  auto r = sim.device->command("Home", nullptr);
  ASSERT_FALSE(r.ok());
  // Init does not clear it while the wire is still broken; once repaired it does.
  EXPECT_FALSE(sim.device->command("Init", nullptr).ok());
  ASSERT_TRUE(sim.device->command("InjectFault", Json{{"leg", 2}, {"fault", "clear"}}).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  auto init = sim.device->command("Init", nullptr);
  ASSERT_TRUE(init.ok()) << init.error().desc;
  EXPECT_EQ(sim.device->state(), DevState::ON);
}

// A configuration whose leg 3 forward switch sits inside the stroke, as a
// mis-adjusted switch would: a z move hits it.
config::HexapodConfig with_early_switch() {
  config::HexapodConfig c = test::m3();
  c.legs.forward_limit_switch[2] = 2.0;
  return c;
}

TEST(Limits, AHitStopsEveryLegNamesTheSwitchAndAllowsOnlyTheWayBack) {
  static const config::HexapodConfig config = with_early_switch();
  SimDriveSpec spec;
  spec.time_scale = 10;
  auto drive = std::make_unique<SimDrive>(config, spec);
  auto device = std::make_shared<HexapodDevice>(config, std::move(drive), HexapodDeviceOptions{});
  ASSERT_TRUE(device->start().ok());
  ASSERT_TRUE(device->command("MoveTo", Json{{"z", 4}}).ok());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (device->state() == DevState::MOVING && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  EXPECT_EQ(device->state(), DevState::ALARM);
  EXPECT_NE(device->status().find("leg 3 forward limit switch"), std::string::npos) << device->status();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  for (bool m : device->estimate().legs.moving) EXPECT_FALSE(m);
  const double z_stopped = device->estimate().pose.z;
  EXPECT_GT(z_stopped, 1.5);
  EXPECT_LT(z_stopped, 2.5);
  // Further into the switch: refused, naming the leg.
  auto further = device->command("MoveTo", Json{{"z", 3}});
  ASSERT_FALSE(further.ok());
  EXPECT_NE(further.error().desc.find("leg 3"), std::string::npos) << further.error().desc;
  EXPECT_EQ(device->state(), DevState::ALARM);
  // Away from it: allowed, and it ends ON.
  ASSERT_TRUE(device->command("MoveTo", Json{{"z", 0}}).ok());
  while (device->state() == DevState::MOVING && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  EXPECT_EQ(device->state(), DevState::ON) << device->status();
  EXPECT_NEAR(device->estimate().pose.z, 0.0, 1e-3);
}

TEST(Faults, MissedStepsDuringAMoveAreRecoveredByStopAndReplan) {
  SimDevice sim(5.0);
  ASSERT_TRUE(sim.device->command("MoveTo", Json{{"z", 3}}).ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // 30 um of lost steps on leg 5: beyond the dynamic leg threshold (22 um).
  ASSERT_TRUE(sim.device->command("InjectFault", Json{{"leg", 5}, {"fault", "missed_steps"}, {"value", 6000}}).ok());
  ASSERT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  expect_at(sim, {0, 0, 3, 0, 0, 0}, "after missed steps");
  const Json d = sim.device->read("diagnostics").value().value["supervisor"];
  EXPECT_GE(d["dynamic_recoveries"].get<int>() + d["corrections"].get<int>(), 1) << d.dump();
}

struct FaultCase {
  const char* fault;
  int leg;
};

class LegFaults : public ::testing::TestWithParam<FaultCase> {};

TEST_P(LegFaults, GiveFaultWithTheLegNamedAndStopAllLegs) {
  SimDevice sim(100.0);
  const FaultCase& f = GetParam();
  ASSERT_TRUE(sim.device->command("InjectFault", Json{{"leg", f.leg}, {"fault", f.fault}, {"value", 1}}).ok());
  ASSERT_TRUE(sim.device->command("MoveTo", Json{{"z", 2}}).ok());
  EXPECT_EQ(sim.wait_idle(), DevState::FAULT) << sim.device->status();
  EXPECT_NE(sim.device->status().find("leg " + std::to_string(f.leg)), std::string::npos) << sim.device->status();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  for (bool m : sim.device->estimate().legs.moving) EXPECT_FALSE(m);
  // Motion is refused in FAULT, with what to do.
  auto w = sim.device->write("z", 0);
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.error().desc.find("Init"), std::string::npos) << w.error().desc;
  // A leg that does not follow its motor may have a wrong encoder: not homed any more.
  EXPECT_EQ(sim.device->read("homed").value().value, false);
  EXPECT_NE(sim.device->status().find("Home"), std::string::npos) << sim.device->status();
  // Once the cause is gone, Init clears the fault; moves wait for a Home, which puts
  // the encoders right again, and then the platform moves to where it is told.
  ASSERT_TRUE(sim.device->command("InjectFault", Json{{"leg", f.leg}, {"fault", "clear"}}).ok());
  auto init = sim.device->command("Init", nullptr);
  ASSERT_TRUE(init.ok()) << init.error().desc;
  EXPECT_EQ(sim.device->state(), DevState::STANDBY) << sim.device->status();
  EXPECT_EQ(move(sim, {0, 0, 1, 0, 0, 0}).rfind("refused", 0), 0u) << sim.device->status();
  ASSERT_TRUE(sim.device->command("Home", nullptr).ok());
  ASSERT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  ASSERT_EQ(move(sim, {0, 0, 1, 0, 0, 0}).rfind("ON", 0), 0u) << sim.device->status();
  expect_at(sim, {0, 0, 1, 0, 0, 0}, std::string(f.fault) + ", homed again");
}

INSTANTIATE_TEST_SUITE_P(Injected, LegFaults,
                         ::testing::Values(FaultCase{"stall", 2}, FaultCase{"encoder_stop", 4}),
                         [](const auto& info) { return std::string(info.param.fault); });

}  // namespace
}  // namespace hexapod::dev
