// Unit tests of the move supervisor alone (issue 25), on the simulator drive turned by
// hand: no device, no worker thread, no wall clock. The rig reads the drive, estimates
// the pose and steps the supervisor as the device's worker does, and applies each
// outcome's state as the device would. Every expectation comes from the physics
// (leg travel at the speed and acceleration limits, braking distance) or from the
// configuration (thresholds, switches, lash), not from what the supervisor prints.
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <cmath>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "hexapod/motion/planner.hpp"
#include "supervisor_rig.hpp"

namespace hexapod::dev {
namespace supervisor_test {

// --- starting a move and finishing it -------------------------------------------------

TEST(MoveSupervisor, AMoveStartsAndEndsInsideTheStaticThresholds) {
  Rig rig;
  const double started_at = rig.now();
  auto start = rig.move_to({0, 0, 0.5, 0, 0, 0});
  ASSERT_TRUE(start.ok()) << start.error().desc;
  EXPECT_EQ(rig.supervisor.phase(), Phase::executing);
  EXPECT_EQ(rig.supervisor.counters().moves, 1);
  ASSERT_TRUE(rig.supervisor.target().has_value());
  EXPECT_NEAR(rig.supervisor.target()->z, 0.5, 1e-12);
  const double lower_bound =
      trapezoid_lower_bound(longest_leg_travel(rig.config, {}, *rig.supervisor.target()), rig.config.legs);
  EXPECT_GE(start.value().plan["duration_s"].get<double>(), lower_bound);
  // Busy: a second start is refused and leaves the first running.
  auto second = rig.move_to({0, 0, 1, 0, 0, 0});
  ASSERT_FALSE(second.ok());
  EXPECT_EQ(second.error().reason, reason::kNotAllowed);
  EXPECT_EQ(rig.supervisor.counters().moves, 1);

  const auto out = rig.run(10);
  ASSERT_TRUE(out.has_value()) << "the move did not end within 10 s";
  EXPECT_EQ(*out->new_state, DevState::ON) << out->status;
  EXPECT_TRUE(contains(out->status, "move complete")) << out->status;
  EXPECT_FALSE(out->reconcile_set_point) << "a completed move keeps the set point it was given";
  EXPECT_TRUE(out->persist);
  EXPECT_GE(rig.now() - started_at, lower_bound);
  EXPECT_EQ(rig.supervisor.phase(), Phase::idle);
  EXPECT_FALSE(rig.supervisor.target().has_value());
  EXPECT_EQ(rig.supervisor.counters().completed, 1);
  EXPECT_TRUE(rig.legs_at_rest());
  expect_inside_static_thresholds(rig, {0, 0, 0.5, 0, 0, 0}, "after the move");
  EXPECT_EQ(rig.supervisor.move_json()["result"], out->status);
}

TEST(MoveSupervisor, FeasibilityPlansAsTheMoveWould) {
  Rig rig;
  const kin::Pose target = kin::pose_from_mm_deg({1, -0.5, 2, 0.1, 0, -0.2});
  auto feasible = rig.supervisor.feasibility(rig.estimate, target, kin::Vec3::Zero(), rig.config.legs.max_speed,
                                             rig.config.legs.max_acceleration);
  ASSERT_TRUE(feasible.ok()) << feasible.error().desc;
  auto start = rig.move_to({1, -0.5, 2, 0.1, 0, -0.2});
  ASSERT_TRUE(start.ok());
  EXPECT_DOUBLE_EQ(feasible.value(), start.value().plan["duration_s"].get<double>());
  // Beyond the workspace (z limit 40 mm): refused with the reason, nothing started.
  auto far = rig.supervisor.feasibility(rig.estimate, kin::pose_from_mm_deg({0, 0, 45, 0, 0, 0}), kin::Vec3::Zero(),
                                        rig.config.legs.max_speed, rig.config.legs.max_acceleration);
  EXPECT_FALSE(far.ok());
}

// --- Stop, Abort, faults ----------------------------------------------------------------

TEST(MoveSupervisor, AStopDeceleratesEveryLegAndEndsWhereThePlatformCameToRest) {
  Rig rig;
  ASSERT_TRUE(rig.move_to({0, 0, 2, 0, 0, 0}).ok());
  rig.run_for(1.0);  // into the cruise (0.45 s of acceleration at 2 mm/s^2 to 0.9 mm/s)
  const double z_at_stop = rig.estimate.pose.z;
  ASSERT_GT(z_at_stop, 0.3);
  ASSERT_TRUE(rig.clock.drive.stop().ok());
  rig.supervisor.request_stop(false);
  EXPECT_EQ(rig.supervisor.phase(), Phase::stopping);
  const auto out = rig.run(5);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out->new_state, DevState::ON);
  EXPECT_TRUE(contains(out->status, "stopped")) << out->status;
  EXPECT_TRUE(out->reconcile_set_point) << "the set point must follow where the platform stopped";
  EXPECT_EQ(rig.supervisor.counters().stops, 1);
  EXPECT_EQ(rig.supervisor.counters().completed, 0);
  EXPECT_TRUE(rig.legs_at_rest());
  // A decelerated stop brakes over about v^2 / 2a of leg travel (0.2 mm): short of the
  // target, past where the stop came, and more than an abort's instant halt.
  const double braking = rig.config.legs.max_speed * rig.config.legs.max_speed / (2 * rig.config.legs.max_acceleration);
  EXPECT_LT(rig.estimate.pose.z, 2.0);
  EXPECT_GT(rig.estimate.pose.z - z_at_stop, 0.5 * braking);
  EXPECT_LT(rig.estimate.pose.z - z_at_stop, 2.0 * braking);
}

TEST(MoveSupervisor, AnAbortStopsEveryLegAtOnce) {
  Rig rig;
  ASSERT_TRUE(rig.move_to({0, 0, 2, 0, 0, 0}).ok());
  rig.run_for(1.0);
  const double z_at_abort = rig.estimate.pose.z;
  ASSERT_TRUE(rig.clock.drive.abort().ok());
  rig.supervisor.request_stop(true);
  const auto out = rig.run(5);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out->new_state, DevState::ON);
  EXPECT_TRUE(contains(out->status, "aborted")) << out->status;
  EXPECT_TRUE(out->reconcile_set_point);
  EXPECT_EQ(rig.supervisor.counters().aborts, 1);
  EXPECT_EQ(rig.supervisor.counters().stops, 0);
  // No braking: within a few samples of leg travel at 0.9 mm/s of where it was.
  EXPECT_LT(std::abs(rig.estimate.pose.z - z_at_abort), 0.02);
}

// While a Stop brakes a plan the legs follow the plan's braking path: their errors are
// taken against it, not against the abandoned target millimetres away.
TEST(MoveSupervisor, LegErrorsDuringAStopAreTakenAgainstTheBrakingPath) {
  Rig rig;
  const kin::Pose target = kin::pose_from_mm_deg({0, 0, 2, 0, 0, 0});
  ASSERT_TRUE(rig.move_to({0, 0, 2, 0, 0, 0}).ok());
  rig.run_for(1.0);
  ASSERT_TRUE(rig.clock.drive.stop().ok());
  rig.supervisor.request_stop(false);
  double worst = 0, worst_against_target = 0;
  std::optional<SupervisorOutcome> out;
  for (int k = 0; k < 20000 && !out; ++k) {
    SupervisorOutcome o = rig.tick(rig.period());
    if (o.new_state) {
      out = o;  // at rest: the device's set point follows where the platform stopped
      break;
    }
    worst = std::max(worst, rig.supervisor.leg_errors(rig.estimate, target, kin::Vec3::Zero()).cwiseAbs().maxCoeff());
    const LegVector to_target = rig.estimate.legs.encoder - kin::leg_deltas(rig.config.geometry, target);
    worst_against_target = std::max(worst_against_target, to_target.cwiseAbs().maxCoeff());
  }
  ASSERT_TRUE(out.has_value());
  EXPECT_LT(worst, rig.config.dynamic_thresholds.leg);
  EXPECT_GT(worst_against_target, 0.5) << "the target is millimetres away: the test would not tell them apart";
  // At rest the reference is the set point the device gives.
  const kin::Pose rest = rig.estimate.pose;
  EXPECT_LT(rig.supervisor.leg_errors(rig.estimate, rest, kin::Vec3::Zero()).cwiseAbs().maxCoeff(),
            rig.config.dynamic_thresholds.leg);
}

TEST(MoveSupervisor, AStalledLegFaultsOnTheLineAndLeavesThePlatformUnhomed) {
  Rig rig;
  ASSERT_TRUE(rig.move_to({0, 0, 2.5, 0, 0, 0}).ok());
  const auto out = rig.inject_and_run(0.7, "stall", 0, 1);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out->new_state, DevState::FAULT) << out->status;
  EXPECT_TRUE(out->hexapod_fault);
  EXPECT_TRUE(out->reconcile_set_point);
  EXPECT_TRUE(contains(out->status, "leg 1")) << out->status;
  EXPECT_TRUE(contains(out->status, "Init")) << out->status;
  EXPECT_FALSE(rig.clock.drive.positions_known()) << "a leg that did not follow may have a wrong encoder";
  EXPECT_EQ(rig.supervisor.counters().faults, 1);
  EXPECT_EQ(rig.supervisor.phase(), Phase::idle);
  rig.clock.now += 0.01;
  EXPECT_TRUE(rig.legs_at_rest());
  // Every leg stopped at once: the true pose stayed on the line (pure z) within the
  // dynamic thresholds, 5 % over for one supervision period of travel.
  const std::optional<kin::Pose> truth = rig.clock.drive.true_pose();
  ASSERT_TRUE(truth.has_value());
  for (int a : {0, 1, 3, 4, 5})
    EXPECT_LT(std::abs(truth->vector()[a]), 1.05 * rig.config.dynamic_thresholds.pose[a]) << kin::kAxisNames[a];
}

TEST(MoveSupervisor, MissedStepsAreRecoveredByStopAndReplan) {
  Rig rig;
  ASSERT_TRUE(rig.move_to({0, 0, 3, 0, 0, 0}).ok());
  // 6000 microsteps are 30 um on leg 5: beyond the dynamic leg threshold of 22 um.
  const auto out = rig.inject_and_run(0.2, "missed_steps", 4, 6000);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out->new_state, DevState::ON) << out->status;
  EXPECT_EQ(rig.supervisor.counters().dynamic_recoveries, 1);
  EXPECT_EQ(rig.supervisor.counters().moves, 1) << "a re-plan is the same move";
  EXPECT_EQ(rig.supervisor.plan_serial(), 2u) << "two plans given to the drive";
  expect_inside_static_thresholds(rig, {0, 0, 3, 0, 0, 0}, "after the re-plan");
}

TEST(MoveSupervisor, APlannedPathIsNotRetriedAfterADynamicFailure) {
  Rig rig;
  const kin::Pose to = kin::pose_from_mm_deg({0, 0, 3, 0, 0, 0});
  const config::HexapodConfig& config = rig.config;
  MoveSupervisor::PathPlanner planner =
      [&](const kin::Pose& from,
          const motion::PlanRequest& request) -> Result<std::shared_ptr<const motion::MovePlan>> {
    motion::PlanResult r = motion::plan_move(config, from, to, request);
    if (!r.ok()) return Error{reason::kOutOfRange, "no plan"};
    return std::make_shared<const motion::MovePlan>(std::move(r.plan));
  };
  auto start = rig.supervisor.start_path(rig.estimate, kin::Vec3::Zero(), config.legs.max_speed,
                                         config.legs.max_acceleration, planner, /*straight=*/true);
  ASSERT_TRUE(start.ok()) << start.error().desc;
  rig.state = DevState::MOVING;
  const auto out = rig.inject_and_run(0.2, "missed_steps", 4, 6000);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out->new_state, DevState::ALARM) << out->status;
  EXPECT_TRUE(contains(out->status, "not retried")) << out->status;
  EXPECT_TRUE(out->reconcile_set_point);
  EXPECT_EQ(rig.supervisor.counters().dynamic_recoveries, 0);
  EXPECT_EQ(rig.supervisor.plan_serial(), 1u);
}

// --- limit switches ---------------------------------------------------------------------

// Leg 3's forward switch inside the stroke, as a mis-adjusted switch would be: a z move hits it.
const config::HexapodConfig& with_early_switch() {
  static const config::HexapodConfig c = [] {
    config::HexapodConfig early = test::m3();
    early.legs.forward_limit_switch[2] = 2.0;
    return early;
  }();
  return c;
}

TEST(MoveSupervisor, ALimitSwitchHitStopsEveryLegAndOnlyTheWayBackIsAllowed) {
  Rig rig(with_early_switch());
  ASSERT_TRUE(rig.move_to({0, 0, 4, 0, 0, 0}).ok());
  const auto hit = rig.run(10);
  ASSERT_TRUE(hit.has_value());
  EXPECT_EQ(*hit->new_state, DevState::ALARM) << hit->status;
  EXPECT_TRUE(contains(hit->status, "leg 3 forward limit switch")) << hit->status;
  EXPECT_TRUE(hit->reconcile_set_point);
  EXPECT_EQ(rig.supervisor.counters().limit_hits, 1);
  rig.clock.now += 0.01;
  EXPECT_TRUE(rig.legs_at_rest());
  const double leg3 = rig.estimate.legs.encoder[2];
  EXPECT_GT(leg3, 2.0 - 0.05);
  EXPECT_LT(leg3, 2.0 + 0.05) << "every leg stopped at the switch";
  // At rest on the switch, in ALARM: it stays so.
  EXPECT_FALSE(rig.tick(0.01).new_state);
  // Further into the switch: refused, naming the leg and what is allowed.
  auto further = rig.move_to({0, 0, 3, 0, 0, 0});
  ASSERT_FALSE(further.ok());
  EXPECT_EQ(further.error().reason, reason::kOutOfRange);
  EXPECT_TRUE(contains(further.error().desc, "leg 3 is on its forward limit switch")) << further.error().desc;
  EXPECT_EQ(rig.supervisor.phase(), Phase::idle);
  // A device that left ALARM while the leg is still on its switch is put back.
  rig.state = DevState::ON;
  const SupervisorOutcome back_to_alarm = rig.tick(0.01);
  ASSERT_TRUE(back_to_alarm.new_state.has_value());
  EXPECT_EQ(*back_to_alarm.new_state, DevState::ALARM);
  EXPECT_TRUE(contains(back_to_alarm.status, "leg 3 is on its forward limit switch")) << back_to_alarm.status;
  // Away from it: allowed, and it ends ON.
  ASSERT_TRUE(rig.move_to({0, 0, 0, 0, 0, 0}).ok());
  const auto home = rig.run(10);
  ASSERT_TRUE(home.has_value());
  EXPECT_EQ(*home->new_state, DevState::ON) << home->status;
  expect_inside_static_thresholds(rig, {0, 0, 0, 0, 0, 0}, "back from the switch");
  // An ALARM whose switches are clear ends.
  rig.state = DevState::ALARM;
  const SupervisorOutcome clear = rig.tick(0.01);
  ASSERT_TRUE(clear.new_state.has_value());
  EXPECT_EQ(*clear.new_state, DevState::ON);
}

// --- supervision at rest ------------------------------------------------------------------

TEST(MoveSupervisor, AtRestASwitchActiveFarFromItsPlaceIsABrokenWire) {
  Rig rig;
  ASSERT_TRUE(rig.clock.drive.inject_fault("reverse_wire", 1, 1).ok());
  // Not judged in FAULT, OFF or INIT: the device is not ready to be judged.
  for (DevState s : {DevState::FAULT, DevState::OFF, DevState::INIT}) {
    rig.state = s;
    EXPECT_FALSE(rig.tick(0.01).new_state) << to_string(s);
  }
  rig.state = DevState::ON;
  const SupervisorOutcome out = rig.tick(0.01);
  ASSERT_TRUE(out.new_state.has_value());
  EXPECT_EQ(*out.new_state, DevState::FAULT);
  EXPECT_TRUE(out.hexapod_fault);
  EXPECT_TRUE(contains(out.status, "leg 2")) << out.status;
  EXPECT_TRUE(contains(out.status, "broken wire")) << out.status;
  // 47.5 mm from its switch (the leg is at home, the switch at -47.5 mm), said in mm.
  const double away = rig.estimate.legs.encoder[1] - rig.config.legs.reverse_limit_switch[1];
  EXPECT_TRUE(contains(out.status, fmt::format("{:.3f} mm away", away))) << out.status;
  EXPECT_EQ(rig.supervisor.counters().faults, 1);
  EXPECT_TRUE(rig.supervisor.standing_fault(rig.estimate).has_value());
  auto home = rig.supervisor.start_homing(rig.estimate, kin::Vec3::Zero(), rig.config.legs.max_speed,
                                          rig.config.legs.max_acceleration);
  ASSERT_FALSE(home.ok());
  EXPECT_TRUE(contains(home.error().desc, "cannot home")) << home.error().desc;
  EXPECT_EQ(rig.supervisor.phase(), Phase::idle);
  ASSERT_TRUE(rig.clock.drive.inject_fault("clear", 1, 0).ok());
  rig.sample();
  EXPECT_FALSE(rig.supervisor.standing_fault(rig.estimate).has_value());
}

TEST(MoveSupervisor, BothSwitchesOfALegActiveAreAFaultWherever) {
  Rig rig;
  ASSERT_TRUE(rig.clock.drive.inject_fault("reverse_wire", 3, 1).ok());
  ASSERT_TRUE(rig.clock.drive.inject_fault("forward_wire", 3, 1).ok());
  rig.sample();
  const std::optional<std::string> f = rig.supervisor.standing_fault(rig.estimate);
  ASSERT_TRUE(f.has_value());
  EXPECT_TRUE(contains(*f, "leg 4: both limit switches")) << *f;
}

// --- the backlash -------------------------------------------------------------------------

TEST(MoveSupervisor, TheBacklashIsUnknownAtStartAndFollowsEachMoveLongerThanTheLash) {
  Rig rig;
  EXPECT_FALSE(rig.supervisor.backlash_known()) << "nothing has moved since start-up";
  ASSERT_TRUE(rig.move_to({0, 0, 0.5, 0, 0, 0}).ok());
  ASSERT_TRUE(rig.run(10).has_value());
  EXPECT_TRUE(rig.supervisor.backlash_known());
  // Every leg lengthened by far more than its lash: each leans on its lengthening side.
  motion::PlanRequest up = rig.supervisor.path_request(rig.estimate, kin::Vec3::Zero(), 0.9, 2);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(up.backlash.last_direction[i], 1) << "leg " << i + 1;
  ASSERT_TRUE(rig.move_to({0, 0, 0, 0, 0, 0}).ok());
  const auto back = rig.run(10);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(*back->new_state, DevState::ON) << back->status;
  motion::PlanRequest down = rig.supervisor.path_request(rig.estimate, kin::Vec3::Zero(), 0.9, 2);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(down.backlash.last_direction[i], -1) << "leg " << i + 1;
  expect_inside_static_thresholds(rig, {0, 0, 0, 0, 0, 0}, "back down, every leg turned round");
}

// The plant starts with every nut on its lengthening side; a first move down shorter
// than any lash (4.4 um and more) leaves the motors inside their lash. The correction
// crosses it, or the nut would never move and the move would end in FAULT.
TEST(MoveSupervisor, AFirstMoveShorterThanTheLashIsCorrectedAcrossTheLash) {
  Rig rig;
  const std::array<double, 6> target{0, 0, -0.003, 0, 0, 0};
  ASSERT_LT(longest_leg_travel(rig.config, {}, kin::pose_from_mm_deg(target)), rig.config.legs.backlash.minCoeff());
  ASSERT_TRUE(rig.move_to(target).ok());
  const auto out = rig.run(20);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out->new_state, DevState::ON) << out->status;
  EXPECT_GE(rig.supervisor.counters().corrections, 1);
  EXPECT_LE(rig.supervisor.counters().corrections, rig.options.max_correction_tries);
  EXPECT_TRUE(rig.supervisor.backlash_known()) << "a correction across the lash tells where the motor sits";
  expect_inside_static_thresholds(rig, target, "a move shorter than the lash");
}

// --- homing -------------------------------------------------------------------------------

// "homing 2/4: ..." -> 2; 0 for any other text.
int homing_step_of(const std::string& text) {
  if (text.rfind("homing ", 0) != 0 || text.size() < 10 || text[8] != '/') return 0;
  return text[7] - '0';
}

TEST(MoveSupervisor, HomingRunsItsFourStepsInOrderAndEndsHomedAtHome) {
  Rig rig(test::m3(), started(false));
  ASSERT_EQ(rig.state, DevState::STANDBY);
  const double begun = rig.now();
  auto start = rig.supervisor.start_homing(rig.estimate, kin::Vec3::Zero(), rig.config.legs.max_speed,
                                           rig.config.legs.max_acceleration);
  ASSERT_TRUE(start.ok()) << start.error().desc;
  rig.state = DevState::MOVING;
  EXPECT_EQ(rig.supervisor.phase(), Phase::homing);
  EXPECT_EQ(rig.supervisor.counters().homings, 1);
  const auto out = rig.run(400, 0.005);
  ASSERT_TRUE(out.has_value()) << "homing did not end within 400 s";
  EXPECT_EQ(*out->new_state, DevState::ON) << out->status;
  EXPECT_TRUE(contains(out->status, "homed")) << out->status;
  EXPECT_TRUE(rig.clock.drive.positions_known());
  expect_inside_static_thresholds(rig, {0, 0, 0, 0, 0, 0}, "after homing");

  // The steps in order, each shown at once and then a few times a second at most.
  std::vector<int> order;
  std::vector<double> first_seen(5, -1);
  for (std::size_t k = 0; k < rig.progress.size(); ++k) {
    const int step = homing_step_of(rig.progress[k].second);
    if (step == 0) continue;
    if (order.empty() || order.back() != step) {
      order.push_back(step);
      first_seen[step] = rig.progress[k].first;
    } else {
      EXPECT_GE(rig.progress[k].first - rig.progress[k - 1].first, 0.25 - 1e-9) << rig.progress[k].second;
    }
  }
  EXPECT_EQ(order, (std::vector<int>{1, 2, 3, 4}));
  // Step 1 takes every leg from 0 to its reverse switch (47.5 mm) at 0.9 mm/s at most.
  const double down = (-rig.config.legs.reverse_limit_switch).maxCoeff() / rig.config.legs.max_speed;
  EXPECT_GE(first_seen[2] - begun, down);
  // Step 1's time left is an upper bound of what homing took (its settling aside).
  ASSERT_FALSE(rig.progress.empty());
  double first_bound = 0;
  ASSERT_EQ(std::sscanf(rig.progress.front().second.c_str() + rig.progress.front().second.find("at most"),
                        "at most %lf s left", &first_bound),
            1)
      << rig.progress.front().second;
  EXPECT_GE(first_bound + 1.0, first_seen[4] - rig.progress.front().first);
}

TEST(MoveSupervisor, HomingFaultsWhenAForwardSwitchOpensOnTheWayDown) {
  Rig rig(test::m3(), started(false));
  ASSERT_TRUE(rig.supervisor.start_homing(rig.estimate, kin::Vec3::Zero(), 0.9, 2).ok());
  rig.state = DevState::MOVING;
  ASSERT_FALSE(rig.run(2, 0.005).has_value());
  ASSERT_TRUE(rig.clock.drive.inject_fault("forward_wire", 3, 1).ok());
  const auto out = rig.run(1, 0.005);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out->new_state, DevState::FAULT);
  EXPECT_TRUE(contains(out->status, "homing: leg 4 forward limit switch")) << out->status;
  rig.clock.now += 0.01;
  EXPECT_TRUE(rig.legs_at_rest());
  EXPECT_FALSE(rig.clock.drive.positions_known());
}

TEST(MoveSupervisor, AStopDuringHomingLeavesThePlatformUnhomed) {
  Rig rig;  // homed, so that homing must forget it
  ASSERT_TRUE(rig.supervisor.start_homing(rig.estimate, kin::Vec3::Zero(), 0.9, 2).ok());
  EXPECT_FALSE(rig.clock.drive.positions_known()) << "homing forgets the positions at once";
  rig.state = DevState::MOVING;
  ASSERT_FALSE(rig.run(1, 0.005).has_value());
  ASSERT_TRUE(rig.clock.drive.stop().ok());
  rig.supervisor.request_stop(false);
  const std::size_t reports = rig.progress.size();
  const auto out = rig.run(5, 0.005);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out->new_state, DevState::STANDBY) << out->status;
  EXPECT_EQ(rig.supervisor.phase(), Phase::idle);
  EXPECT_EQ(rig.supervisor.counters().stops, 1);
  // While it stops, the status is the Stop's (the device's), not a homing step's.
  EXPECT_EQ(rig.progress.size(), reports) << rig.progress.back().second;
}

// --- the drive's clock and the supervision rate ------------------------------------------

TEST(MoveSupervisor, TheSupervisionRateLetsALegTravelAtMostAFractionOfTheDynamicLegThreshold) {
  Rig rig;
  const double speed = rig.config.legs.max_speed;
  EXPECT_NEAR(rig.supervisor.supervision_rate_hz(), speed / (0.05 * rig.config.dynamic_thresholds.leg), 1e-9);
  // Travel between two checks at full speed: 5 % of the threshold.
  EXPECT_NEAR(speed * rig.period(), 0.05 * rig.config.dynamic_thresholds.leg, 1e-12);
  Json thresholds = rig.supervisor.thresholds_json();
  thresholds["dynamic"]["leg_um"] = 1.0;  // 18 kHz wanted: held at the estimate rate's ceiling
  rig.supervisor.restore_thresholds(thresholds);
  EXPECT_DOUBLE_EQ(rig.supervisor.supervision_rate_hz(), MoveSupervisor::kMaxSupervisionRateHz);
  thresholds["dynamic"]["leg_um"] = 1e6;  // 0.018 Hz wanted: at least once a second
  rig.supervisor.restore_thresholds(thresholds);
  EXPECT_DOUBLE_EQ(rig.supervisor.supervision_rate_hz(), 1.0);
}

TEST(MoveSupervisor, ThresholdsComeBackAsTheyWereKeptAndBadOnesChangeNothing) {
  Rig rig;
  const Json kept = rig.supervisor.thresholds_json();
  EXPECT_DOUBLE_EQ(kept["static"]["leg_um"].get<double>(), rig.config.static_thresholds.leg * 1e3);
  EXPECT_DOUBLE_EQ(kept["dynamic"]["pose_um_urad"][3].get<double>(), rig.config.dynamic_thresholds.pose[3] * 1e6);
  Json bad = kept;
  bad["static"]["pose_um_urad"][2] = 0;
  EXPECT_THROW(rig.supervisor.restore_thresholds(bad), std::runtime_error);
  EXPECT_EQ(rig.supervisor.thresholds_json(), kept);
  Json tighter = kept;
  tighter["static"]["leg_um"] = 0.05;
  rig.supervisor.restore_thresholds(tighter);
  EXPECT_DOUBLE_EQ(rig.supervisor.static_thresholds().leg, 0.05e-3);
}

// An emulator at --time-scale 20 runs its clock 20 times faster than the wall clock:
// a move's duration is said in both.
TEST(MoveSupervisor, AtATimeScaleAMoveSaysItsDurationInControllerAndWallClockTime) {
  Rig rig(test::m3(), started(true), 20);
  for (int k = 0; k < 200; ++k) rig.tick(0.05);  // 10 s of drive time, 0.5 s of wall-clock time
  auto start = rig.move_to({0, 0, 0.5, 0, 0, 0});
  ASSERT_TRUE(start.ok());
  const double d = start.value().plan["duration_s"].get<double>();
  EXPECT_TRUE(contains(start.value().description,
                       fmt::format("{:.3f} s of controller time ({:.3f} s wall-clock at x20)", d, d / 20)))
      << start.value().description;
}

TEST(MoveSupervisor, AtWallClockSpeedAMoveSaysItsDurationOnce) {
  Rig rig;
  for (int k = 0; k < 20; ++k) rig.tick(0.05);
  auto start = rig.move_to({0, 0, 0.5, 0, 0, 0});
  ASSERT_TRUE(start.ok());
  const double d = start.value().plan["duration_s"].get<double>();
  const std::string& text = start.value().description;
  EXPECT_EQ(text.substr(text.size() - fmt::format(" in {:.3f} s", d).size()), fmt::format(" in {:.3f} s", d)) << text;
}

}  // namespace supervisor_test
}  // namespace hexapod::dev
