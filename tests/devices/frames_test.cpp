// User and object frames, user limits, stored positions and Reach on a device over
// the simulator (docs/frames.md). Independent expectations: the platform's place is
// T_MP = T_MU * T_UO * T_PO^-1 and its legs are the inverse kinematics of T_MP.
#include <gtest/gtest.h>

#include <cstdio>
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

TEST(Frames, AFrameAndTheLegErrorsReadWithoutFloatNoise) {
  // 30 deg round-trips through radians as 29.999999999999996, and -1.8 mm of a leg error
  // as -1.8000000000000003: a person reads the numbers typed, a leg error on a 1 nm grid.
  SimDevice sim(20.0);
  const std::array<double, 6> typed = {0.1, -1.8, 0, 0, 0, 30};
  ASSERT_TRUE(write(sim, "user_frame", six(typed)).ok());
  EXPECT_EQ(numbers(sim.device->read("user_frame").value().value), typed);
  run(sim, "MoveTo", six({0.2, 0.1, 0.3, 0.01, 0.02, -29.95}));  // the machine psi near 0 in a frame turned 30 deg
  const Json errors = sim.device->read("leg_errors").value().value;
  for (const auto& e : errors) {
    const double um = e.get<double>();
    EXPECT_EQ(um, std::round(um * 1000) / 1000 + 0.0) << "a leg error of " << um << " um off the 1 nm grid";
  }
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

// --- issue 24 ---------------------------------------------------------------------

Quality quality(SimDevice& sim, const std::string& attr) { return sim.device->read(attr).value().quality; }

// Item 14: a write of the limits, a frame or the pivot that would leave the platform
// outside the user limits is refused naming the axis, its value and the limit.
TEST(UserLimits, AWriteThatLeavesThePlatformOutsideThemIsRefusedNamingTheAxis) {
  SimDevice sim(20.0);
  run(sim, "MoveTo", Json{{"z", -0.0018}});
  const Status limits = write(sim, "user_limits", Json{{"z", {-0.5, -0.2}}});
  ASSERT_FALSE(limits.ok());
  EXPECT_EQ(limits.error().reason, reason::kOutOfRange);
  EXPECT_NE(limits.error().desc.find("user_limits refused: the platform is outside them: z = -0.0018 mm is above the "
                                     "user limit -0.2 mm"),
            std::string::npos)
      << limits.error().desc;
  EXPECT_EQ(sim.device->read("user_limits").value().value, Json::object());
  ASSERT_TRUE(write(sim, "user_limits", Json{{"z", {-1.0, 1.0}}, {"y", {-0.05, 0.05}}}).ok());
  // A user frame 5 mm up reads z = -5.0018 mm.
  const Status frame = write(sim, "user_frame", six({0, 0, 5, 0, 0, 0}));
  ASSERT_FALSE(frame.ok());
  EXPECT_NE(frame.error().desc.find("user_frame refused: the platform would be outside the user limits in it: "
                                    "z = -5.0018 mm is below the user limit -1 mm"),
            std::string::npos)
      << frame.error().desc;
  EXPECT_EQ(numbers(sim.device->read("user_frame").value().value), (std::array<double, 6>{}));
  // Tilted 1 deg about x, a pivot 100 mm up reads y 1.7 mm off.
  run(sim, "MoveTo", Json{{"phi", 1.0}});
  auto pivot = sim.device->command("SetPivot", Json{0, 0, 100});
  ASSERT_FALSE(pivot.ok());
  EXPECT_EQ(pivot.error().reason, reason::kOutOfRange);
  EXPECT_NE(pivot.error().desc.find("the pivot refused: the platform would be outside the user limits in it: y = "),
            std::string::npos)
      << pivot.error().desc;
  EXPECT_EQ(sim.device->read("pivot").value().value, (Json{0.0, 0.0, 0.0}));
  // One that keeps it inside is taken.
  EXPECT_TRUE(sim.device->command("SetPivot", Json{0, 0, 1}).ok());
  EXPECT_EQ(sim.device->state(), DevState::ON);
}

// Item 14: limits loaded at start-up with the platform outside them: a move that brings
// no axis farther outside runs, Reach says how far each axis can go, readings say ALARM.
TEST(UserLimits, APlatformOutsideThemMayComeBackAndReachSaysHowFar) {
  const std::string file = frames_file("outside");
  {
    SimDevice inside(20.0, true, {0, 0, -0.3, 0, 0, 0}, file);
    ASSERT_TRUE(write(inside, "user_limits", Json{{"z", {-0.5, -0.2}}}).ok());
    inside.device->shutdown();
  }
  SimDevice sim(20.0, true, {}, file);  // at home: z = 0 is 0.2 mm above its limit
  ASSERT_EQ(sim.device->read("user_limits").value().value, (Json{{"z", {-0.5, -0.2}}}));
  EXPECT_EQ(quality(sim, "z"), Quality::ALARM);
  EXPECT_EQ(quality(sim, "position"), Quality::ALARM);  // the worst of its axes'
  EXPECT_EQ(quality(sim, "x"), Quality::VALID);
  auto reach = sim.device->command("Reach", nullptr);
  ASSERT_TRUE(reach.ok()) << reach.error().desc;
  EXPECT_LT(reach.value()["x"][0].get<double>(), -1.0) << reach.value().dump();
  EXPECT_GT(reach.value()["x"][1].get<double>(), 1.0) << reach.value().dump();
  // z only down, as far as its lower limit: up is farther out, below -0.5 mm outside on the other side.
  EXPECT_NEAR(reach.value()["z"][0].get<double>(), -0.5, 1e-3) << reach.value().dump();
  EXPECT_NEAR(reach.value()["z"][1].get<double>(), 0.0, 1e-3) << reach.value().dump();
  // Another axis moves: z stays as far outside as it was.
  run(sim, "MoveTo", Json{{"x", 0.1}});
  auto farther = sim.device->command("MoveTo", Json{{"z", 0.05}});
  ASSERT_FALSE(farther.ok());
  EXPECT_EQ(farther.error().reason, reason::kOutOfRange);
  EXPECT_NE(farther.error().desc.find("z = 0.05 mm is above the user limit -0.2 mm"), std::string::npos)
      << farther.error().desc;
  EXPECT_NE(farther.error().desc.find("may only come closer"), std::string::npos) << farther.error().desc;
  EXPECT_FALSE(sim.device->command("CheckMove", Json{{"z", 0.05}}).value()["reachable"].get<bool>());
  EXPECT_NE(sim.device->command("MoveTo", Json{{"z", -0.6}}).error().desc.find("outside them on the other side"),
            std::string::npos);
  run(sim, "MoveTo", Json{{"z", -0.1}});  // closer
  EXPECT_FALSE(sim.device->command("MoveTo", Json{{"z", -0.05}}).ok());
  // Inside, its readings are VALID, and it may not leave again.
  run(sim, "MoveTo", Json{{"z", -0.3}});
  EXPECT_EQ(quality(sim, "z"), Quality::VALID);
  EXPECT_EQ(quality(sim, "position"), Quality::VALID);
  EXPECT_FALSE(sim.device->command("MoveTo", Json{{"z", -0.1}}).ok());
}

// Item 15: SavePosition stores what was given, checked as a move's target, or nothing.
TEST(Positions, SaveStoresWhatWasGivenOrRefusesNamingWhy) {
  SimDevice sim(20.0);
  ASSERT_TRUE(write(sim, "user_limits", Json{{"z", {-1.0, 1.0}}}).ok());
  const std::vector<std::pair<Json, std::string>> refused = {
      {Json{{"name", "q"}, {"pos", {{"z", 5}}}}, "'pos' is not a SavePosition field (name, pose)"},
      {Json{{"name", "b"}, {"z", 0.5}}, "'z' is not a SavePosition field (name, pose)"},
      {Json{{"pose", {{"z", 0.5}}}}, "SavePosition takes a name"},
      {Json{{"name", "p"}, {"pose", {{"z", 500}}}}, "position 'p' not stored: z = 500 mm"},
      {Json{{"name", "p"}, {"pose", {{"z", 2}}}}, "z = 2 mm is above the user limit 1 mm"},
      {Json{{"name", "p"}, {"pose", {{"w", 2}}}}, "'w' is not an axis"},
      {Json{{"name", "p"}, {"pose", 3}}, "pose is {axis: value} or 6 numbers"},
  };
  for (const auto& [argument, words] : refused) {
    auto r = sim.device->command("SavePosition", argument);
    ASSERT_FALSE(r.ok()) << argument.dump();
    EXPECT_NE(r.error().desc.find(words), std::string::npos) << argument.dump() << ": " << r.error().desc;
  }
  EXPECT_EQ(sim.device->read("positions").value().value, Json::object());
  ASSERT_TRUE(sim.device->command("SavePosition", Json{{"name", "b"}, {"pose", {{"x", -0.5}, {"z", 0.5}}}}).ok());
  const Json b = sim.device->read("positions").value().value["b"]["pose"];
  EXPECT_EQ(b[0].get<double>(), -0.5);
  EXPECT_EQ(b[2].get<double>(), 0.5);
}

// Items 15 and 16: without a known place (not homed) nothing is stored and Reach
// answers nothing, refused as a move is.
TEST(Positions, NotHomedNothingIsStoredAndReachIsRefused) {
  SimDevice sim(20.0, /*start_homed=*/false);
  ASSERT_EQ(sim.device->state(), DevState::STANDBY);
  auto save = sim.device->command("SavePosition", Json("a"));
  ASSERT_FALSE(save.ok());
  EXPECT_EQ(save.error().reason, reason::kNotHomed);
  EXPECT_NE(save.error().desc.find("position 'a' not stored: the platform is not homed"), std::string::npos)
      << save.error().desc;
  auto reach = sim.device->command("Reach", nullptr);
  ASSERT_FALSE(reach.ok());
  EXPECT_EQ(reach.error().reason, reason::kNotHomed) << reach.error().desc;
  EXPECT_EQ(reach.error().reason, sim.device->command("MoveTo", Json{{"z", 0.1}}).error().reason);
  EXPECT_FALSE(sim.device->command("Reach", Json{{"direction", {0, 0, 1, 0, 0, 0}}}).ok());
  EXPECT_EQ(sim.device->read("positions").value().value, Json::object());
}

// Item 17: in shifted and rotated frames a move's reply and the status name the target
// in the user frame; its machine values are there as machine_target.
TEST(Frames, RepliesAndStatusSpeakInTheUserFrame) {
  SimDevice sim(20.0);
  ASSERT_TRUE(write(sim, "user_frame", six(kUser)).ok());
  ASSERT_TRUE(write(sim, "object_frame", six(kObject)).ok());
  std::array<double, 6> asked = numbers(sim.device->read("position").value().w_value);
  asked[4] = 0.0;
  auto r = sim.device->command("MoveTo", Json{{"phi", 0.0}});
  ASSERT_TRUE(r.ok()) << r.error().desc;
  const std::string message = r.value()["message"].get<std::string>();
  std::array<double, 6> said{};
  ASSERT_EQ(std::sscanf(message.c_str(), "moving to (%lf, %lf, %lf mm, %lf, %lf, %lf deg)", &said[0], &said[1],
                        &said[2], &said[3], &said[4], &said[5]),
            6)
      << message;
  const std::array<double, 6> target = numbers(r.value()["target"]);
  for (int a = 0; a < 6; ++a) {
    EXPECT_NEAR(said[a], asked[a], a < 3 ? 1e-4 : 1e-6) << kin::kAxisNames[a] << ": " << message;
    EXPECT_NEAR(target[a], asked[a], a < 3 ? 1e-6 : 1e-6) << kin::kAxisNames[a];
  }
  const std::string status = sim.device->status();
  if (sim.device->state() == DevState::MOVING) {
    EXPECT_EQ(status, message);
  }
  EXPECT_EQ(sim.wait_idle(), DevState::ON);
  const std::array<double, 6> machine = numbers(sim.device->read("machine_position").value().value);
  const std::array<double, 6> machine_target = numbers(r.value()["machine_target"]);
  for (int a = 0; a < 6; ++a) EXPECT_NEAR(machine[a], machine_target[a], a < 3 ? 2e-3 : 2e-4) << kin::kAxisNames[a];
}

// Item 17: in a rotated user frame a refusal by the machine's range says whose values it
// names (the platform's in the machine frame), not as if they were the axes asked.
TEST(Frames, ARefusalByTheMachinesRangeSaysItNamesThePlatformInTheMachineFrame) {
  SimDevice sim(20.0);
  ASSERT_TRUE(write(sim, "user_frame", six({0, 0, 0, 0, 0, 30})).ok());
  auto refused = sim.device->command("MoveTo", Json{{"x", 9.0}});  // the platform's y = 4.5 mm, x = 7.8 mm: fine
  ASSERT_TRUE(refused.ok()) << refused.error().desc;
  ASSERT_EQ(sim.wait_idle(), DevState::ON);
  refused = sim.device->command("MoveTo", Json{{"x", 12.0}});  // y = 6 mm, beyond the machine's 5 mm
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.error().desc.find("the platform in the machine frame (about the object frame's origin): y = 6"),
            std::string::npos)
      << refused.error().desc;
  const Json check = sim.device->command("CheckMove", Json{{"x", 12.0}}).value();
  EXPECT_NE(check["reasons"][0].get<std::string>().find("the platform in the machine frame"), std::string::npos)
      << check.dump();
  EXPECT_EQ(check["details"][0]["limit_kind"], "machine");
}

// Item 17: a change of phi below its resolution (0.5 urad) names phi, and no axis the
// user did not move, in shifted and rotated frames.
TEST(Frames, AResolutionWarningNamesOnlyTheAxesTheUserMoved) {
  SimDevice sim(20.0);
  ASSERT_TRUE(write(sim, "user_frame", six(kUser)).ok());
  ASSERT_TRUE(write(sim, "object_frame", six(kObject)).ok());
  const double below = kin::rad_to_deg(0.15e-6);
  auto small = sim.device->command("MoveRelative", Json{{"phi", below}});
  ASSERT_TRUE(small.ok()) << small.error().desc;
  EXPECT_EQ(small.value().value("warning", ""), "the change is below the axis resolution: phi 0.15 urad (resolution "
                                                "0.5 urad)")
      << small.value().dump();
  EXPECT_EQ(sim.wait_idle(), DevState::ON);
}

}  // namespace
}  // namespace hexapod::dev
