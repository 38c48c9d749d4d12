// User and object frames, user limits, stored positions and Reach on a device over
// the simulator (docs/frames.md). Independent expectations: the platform's place is
// T_MP = T_MU * T_UO * T_PO^-1 and its legs are the inverse kinematics of T_MP.
#include <gtest/gtest.h>

#include <filesystem>

#include "device_test_support.hpp"
#include "hexapod/kinematics/frames.hpp"
#include "hexapod/kinematics/inverse.hpp"

namespace hexapod::dev {
namespace {

using test::SimDevice;

constexpr double kLegTolerance = 1.5e-3;  // mm: the static thresholds (1 um on the M3) and an encoder count

std::string frames_file(const std::string& name) {
  const auto dir = std::filesystem::path(HEXAPOD_BINARY_DIR) / "test-scratch" / ("frames_" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return (dir / "properties.json").string();
}

kin::Pose mm_deg(const std::array<double, 6>& v) { return kin::pose_from_mm_deg(v); }

Json six(const std::array<double, 6>& v) { return Json(std::vector<double>(v.begin(), v.end())); }

std::array<double, 6> numbers(const Json& j) {
  std::array<double, 6> out{};
  for (int i = 0; i < 6; ++i) out[i] = j.at(i).get<double>();
  return out;
}

Status write(SimDevice& sim, const std::string& attr, const Json& value) { return sim.device->write(attr, value); }

Json run(SimDevice& sim, const std::string& command, const Json& arg) {
  auto r = sim.device->command(command, arg);
  EXPECT_TRUE(r.ok()) << command << " " << arg.dump() << ": " << r.error().desc;
  EXPECT_EQ(sim.wait_idle(), DevState::ON) << sim.device->status();
  return r.ok() ? r.value() : Json();
}

const std::array<double, 6> kUser = {1.5, -2.0, 0.5, 0.3, -0.2, 1.0};    // U in M (mm, deg)
const std::array<double, 6> kObject = {0.0, 40.0, 25.0, 0.0, 0.0, 90.0};  // O in P: turned 90 deg about z

TEST(Frames, AMoveInAUserFrameLandsWhereTMPSays) {
  SimDevice sim(20.0);
  ASSERT_TRUE(write(sim, "user_frame", six(kUser)).ok());
  ASSERT_TRUE(write(sim, "object_frame", six(kObject)).ok());
  // At home the axes read the home platform in these frames (psi about 90 deg: O is turned).
  std::array<double, 6> axes = numbers(sim.device->read("position").value().w_value);
  const std::array<double, 6> change = {0.4, -0.3, 0.8, 0.02, -0.03, 0.05};
  for (int a = 0; a < 6; ++a) axes[a] += change[a];
  run(sim, "MoveTo", six(axes));
  // Independently: T_MP = T_MU T_UO T_PO^-1, the legs its inverse kinematics about P's origin.
  const kin::Transform mp = kin::Transform::from_pose(mm_deg(kUser)) * kin::Transform::from_pose(mm_deg(axes)) *
                            kin::Transform::from_pose(mm_deg(kObject)).inverse();
  const kin::LegVector expected = kin::leg_lengths(test::m3().geometry, mp.to_pose());
  const auto legs = sim.device->read("leg_lengths").value().value;
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(legs[i].get<double>(), expected[i], kLegTolerance) << "leg " << i + 1;
  // machine_position reads T_MP, and the axes read what was asked.
  const auto machine = numbers(sim.device->read("machine_position").value().value);
  const kin::Pose truth = mp.to_pose();
  EXPECT_NEAR(machine[0], truth.x, 2e-3);
  EXPECT_NEAR(machine[2], truth.z, 2e-3);
  EXPECT_NEAR(machine[5], kin::rad_to_deg(truth.psi), 2e-4);
  const auto position = numbers(sim.device->read("position").value().value);
  for (int a = 0; a < 6; ++a) EXPECT_NEAR(position[a], axes[a], a < 3 ? 2e-3 : 2e-4) << kin::kAxisNames[a];
}

TEST(Frames, ChangingAFrameMovesNothingAndTheAxesFollow) {
  SimDevice sim(20.0);
  run(sim, "MoveTo", Json{{"z", 1.0}});
  const Json legs_before = sim.device->read("leg_lengths").value().value;
  ASSERT_TRUE(write(sim, "user_frame", six({0, 0, 1.0, 0, 0, 0})).ok());
  EXPECT_EQ(sim.device->state(), DevState::ON);
  EXPECT_NEAR(sim.read_number("z"), 0.0, 2e-3);  // U is 1 mm up: the platform is at its origin
  EXPECT_EQ(sim.device->read("leg_lengths").value().value, legs_before);
  // A move of 0 in the new frame does not move either.
  const Json check = sim.device->command("CheckMove", Json{{"z", 0.0}}).value();
  EXPECT_TRUE(check["reachable"].get<bool>()) << check.dump();
}

TEST(Frames, AnObjectFrameRelativeMoveGoesAlongTheObjectsAxes) {
  SimDevice sim(20.0);
  ASSERT_TRUE(write(sim, "object_frame", six(kObject)).ok());  // O's x is the platform's y
  const double x0 = sim.read_number("x"), y0 = sim.read_number("y");
  run(sim, "MoveRelative", Json{{"x", 0.5}, {"frame", "object"}});
  // U is M here (zero user frame), and O is turned 90 deg: O's x is U's y.
  EXPECT_NEAR(sim.read_number("y") - y0, 0.5, 2e-3);
  EXPECT_NEAR(sim.read_number("x") - x0, 0.0, 2e-3);
  // In the user frame (the default) x is x.
  run(sim, "MoveRelative", Json{{"x", 0.2}});
  EXPECT_NEAR(sim.read_number("x") - x0, 0.2, 2e-3);
  auto bad = sim.device->command("MoveRelative", Json{{"x", 0.1}, {"frame", "tool"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.error().desc.find("\"object\""), std::string::npos) << bad.error().desc;
}

TEST(UserLimits, RefuseWithTheRightWordsAndMoveNothing) {
  SimDevice sim(20.0);
  ASSERT_TRUE(write(sim, "user_limits", Json{{"z", {-1.0, 1.0}}}).ok());
  auto refused = sim.device->command("MoveTo", Json{{"z", 2.0}});
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().reason, reason::kOutOfRange);
  EXPECT_NE(refused.error().desc.find("z = 2 mm is above the user limit 1 mm (user_limits"), std::string::npos)
      << refused.error().desc;
  EXPECT_NE(refused.error().desc.find("from here (the other axes where they are) z from -1 to 1 mm"), std::string::npos)
      << refused.error().desc;
  EXPECT_EQ(sim.device->state(), DevState::ON);
  const Json check = sim.device->command("CheckMove", Json{{"z", 2.0}}).value();
  EXPECT_FALSE(check["reachable"].get<bool>());
  EXPECT_EQ(check["details"][0]["limit_kind"], "user");
  // The machine's own limit is named as such.
  const Json machine = sim.device->command("CheckMove", Json{{"x", 500.0}}).value();
  EXPECT_EQ(machine["details"][0]["limit_kind"], "machine") << machine.dump();
  // Bad limits change nothing.
  for (const Json& bad : {Json{{"q", {0, 1}}}, Json{{"z", {1, -1}}}, Json{{"z", {0}}}, Json(3)})
    EXPECT_EQ(write(sim, "user_limits", bad).error().reason, reason::kInvalidValue) << bad.dump();
  EXPECT_EQ(sim.device->read("user_limits").value().value, (Json{{"z", {-1.0, 1.0}}}));
}

TEST(Positions, SaveGotoAndDeleteAndTheyGoToThePlaceNotTheNumbers) {
  SimDevice sim(20.0);
  run(sim, "MoveTo", Json{{"z", 0.6}, {"theta", 0.01}});
  ASSERT_TRUE(sim.device->command("SavePosition", Json("in-beam")).ok());
  const Json legs_saved = sim.device->read("leg_lengths").value().value;
  ASSERT_TRUE(sim.device->command("SavePosition", Json{{"name", "park"}, {"pose", {{"z", -0.5}}}}).ok());
  const Json positions = sim.device->read("positions").value().value;
  EXPECT_NEAR(positions["park"]["pose"][2].get<double>(), -0.5, 1e-12);
  EXPECT_NEAR(positions["park"]["pose"][3].get<double>(), 0.01, 2e-4);  // the other axes from the set point
  run(sim, "GotoPosition", Json("park"));
  EXPECT_NEAR(sim.read_number("z"), -0.5, 2e-3);
  // Other frames: the stored position goes to the same place of the platform.
  ASSERT_TRUE(write(sim, "user_frame", six(kUser)).ok());
  const Json went = run(sim, "GotoPosition", Json("in-beam"));
  EXPECT_TRUE(went.contains("converted")) << went.dump();
  const Json legs_now = sim.device->read("leg_lengths").value().value;
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(legs_now[i].get<double>(), legs_saved[i].get<double>(), kLegTolerance);
  ASSERT_TRUE(sim.device->command("DeletePosition", Json("park")).ok());
  auto gone = sim.device->command("GotoPosition", Json("park"));
  ASSERT_FALSE(gone.ok());
  EXPECT_NE(gone.error().desc.find("stored: in-beam"), std::string::npos) << gone.error().desc;
  EXPECT_FALSE(sim.device->command("SavePosition", Json("no spaces")).ok());
}

TEST(Positions, FramesLimitsAndPositionsSurviveARestart) {
  const std::string file = frames_file("restart");
  {
    SimDevice sim(20.0, true, {}, file);
    ASSERT_TRUE(write(sim, "user_frame", six(kUser)).ok());
    ASSERT_TRUE(write(sim, "object_frame", six(kObject)).ok());
    ASSERT_TRUE(write(sim, "user_limits", Json{{"x", {-2.0, 2.0}}}).ok());
    ASSERT_TRUE(sim.device->command("SavePosition", Json("a")).ok());
    sim.device->shutdown();
  }
  SimDevice again(20.0, true, {}, file);
  EXPECT_EQ(numbers(again.device->read("user_frame").value().value), kUser);
  EXPECT_EQ(numbers(again.device->read("object_frame").value().value), kObject);
  EXPECT_EQ(again.device->read("user_limits").value().value, (Json{{"x", {-2.0, 2.0}}}));
  EXPECT_TRUE(again.device->read("positions").value().value.contains("a"));
}

TEST(Reach, AgreesWithCheckMoveAtItsBounds) {
  SimDevice sim(20.0);
  run(sim, "MoveTo", Json{{"z", 1.0}, {"phi", 0.05}});
  const Json reach = sim.device->command("Reach", nullptr).value();
  for (const char* axis : {"x", "y", "z", "theta", "phi", "psi"}) {
    const double lo = reach[axis][0].get<double>(), hi = reach[axis][1].get<double>();
    ASSERT_LT(lo, hi) << axis;
    const bool angular = std::string(axis).size() > 1;
    const double step = angular ? 1e-4 : 1e-3;  // 1 um, and about 2 urad
    auto reachable = [&](double v) {
      return sim.device->command("CheckMove", Json{{axis, v}}).value()["reachable"].get<bool>();
    };
    EXPECT_TRUE(reachable(hi)) << axis << " " << hi;
    EXPECT_TRUE(reachable(lo)) << axis << " " << lo;
    EXPECT_FALSE(reachable(hi + step)) << axis << " " << hi;
    EXPECT_FALSE(reachable(lo - step)) << axis << " " << lo;
  }
  // Along a direction: the end is reachable, a little further is not.
  const Json along = sim.device->command("Reach", Json{{"direction", {1, 0, 1, 0, 0, 0}}}).value();
  const double t = along["step"].get<double>();
  ASSERT_GT(t, 0);
  EXPECT_TRUE(sim.device->command("CheckMove", along["end"]).value()["reachable"].get<bool>()) << along.dump();
  const Json beyond = {{"x", along["end"]["x"].get<double>() + 1e-3}, {"z", along["end"]["z"].get<double>() + 1e-3}};
  EXPECT_FALSE(sim.device->command("CheckMove", beyond).value()["reachable"].get<bool>()) << along.dump();
}

TEST(MoveLegs, MovesTheLegsToTheirNewDeltasAndNoOtherLeg) {
  SimDevice sim(20.0);
  const Json before = sim.device->read("leg_deltas").value().value;
  Json target = before;
  target[0] = before[0].get<double>() + 0.01;
  run(sim, "MoveLegs", target);
  const Json after = sim.device->read("leg_deltas").value().value;
  EXPECT_NEAR(after[0].get<double>(), before[0].get<double>() + 0.01, kLegTolerance);
  for (int i = 1; i < 6; ++i) EXPECT_NEAR(after[i].get<double>(), before[i].get<double>(), kLegTolerance) << "leg " << i + 1;
  // Beyond the stroke: refused, naming the leg, and nothing moves.
  target[3] = 100.0;
  auto refused = sim.device->command("MoveLegs", target);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().reason, reason::kOutOfRange);
  EXPECT_NE(refused.error().desc.find("leg 4"), std::string::npos) << refused.error().desc;
  EXPECT_EQ(sim.device->state(), DevState::ON);
  EXPECT_FALSE(sim.device->command("MoveLegs", Json{1, 2, 3}).ok());
}

}  // namespace
}  // namespace hexapod::dev
