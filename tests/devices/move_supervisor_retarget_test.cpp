// The supervisor's retarget (issue 26): a straight move given a new target while it
// runs brakes along its line, as Stop brakes it, and goes on from rest to the new
// target under the same closed loop; a refused retarget leaves the move as it was.
// On the simulator drive turned by hand; the expectations come from the physics (the
// braking distance at the acceleration limit, the line) and the configuration.
#include <gtest/gtest.h>

#include <cmath>

#include "supervisor_rig.hpp"

namespace hexapod::dev {
namespace supervisor_test {

Result<MoveStart> retarget(Rig& rig, const std::array<double, 6>& target_mm_deg) {
  return rig.supervisor.retarget(rig.estimate, kin::pose_from_mm_deg(target_mm_deg));
}

TEST(MoveSupervisorRetarget, BrakesAlongTheLineThenEndsAtTheNewTarget) {
  Rig rig;
  ASSERT_TRUE(rig.move_to({0, 0, 2, 0, 0, 0}).ok());
  rig.run_for(1.0);  // cruising at the leg speed limit
  const kin::Pose at_write = rig.estimate.pose;
  const LegVector legs_at_write = rig.estimate.legs.encoder;
  auto started = retarget(rig, {0.5, 0, 1, 0, 0, 0});
  ASSERT_TRUE(started.ok()) << started.error().desc;
  EXPECT_TRUE(contains(started.value().description, "retargeting: braking along the present line")) << started.value().description;
  EXPECT_EQ(rig.supervisor.phase(), Phase::retargeting);
  EXPECT_EQ(rig.supervisor.counters().retargets, 1);
  EXPECT_NEAR(rig.supervisor.target()->z, 1.0, 1e-12);

  // The braking stays on the old line (a z move: x, y and the angles do not change)
  // and takes at most v^2 / 2a of leg travel: the legs decelerate within their limit.
  const config::Thresholds& fine = rig.config.static_thresholds;
  const double braking = rig.config.legs.max_speed * rig.config.legs.max_speed / (2 * rig.config.legs.max_acceleration);
  for (int k = 0; k < 20000 && rig.supervisor.phase() == Phase::retargeting; ++k) {
    ASSERT_FALSE(rig.tick(rig.period()).new_state) << "a transition while braking";
    for (int a : {0, 1, 3, 4, 5})
      ASSERT_NEAR(rig.estimate.pose.vector()[a], at_write.vector()[a], fine.pose[a] + 1e-9)
          << kin::kAxisNames[a] << " left the line while braking, at " << rig.now() << " s";
  }
  ASSERT_EQ(rig.supervisor.phase(), Phase::executing) << "the new line did not start once the legs stood";
  const double z_at_rest = rig.estimate.pose.z;
  EXPECT_GT(z_at_rest, at_write.z) << "a brake goes on in the direction of travel";
  const double leg_braking = (rig.estimate.legs.encoder - legs_at_write).cwiseAbs().maxCoeff();
  EXPECT_LT(leg_braking, 1.1 * braking + 1e-4) << "faster than the acceleration limit allows";
  EXPECT_GT(leg_braking, 0.5 * braking) << "not a braking: an abort's instant halt";

  const auto out = rig.run(20);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out->new_state, DevState::ON) << out->status;
  EXPECT_TRUE(contains(out->status, "move complete")) << out->status;
  EXPECT_FALSE(out->reconcile_set_point) << "the new target is the set point";
  EXPECT_EQ(rig.supervisor.counters().moves, 1);
  EXPECT_EQ(rig.supervisor.counters().completed, 1);
  EXPECT_EQ(rig.supervisor.counters().faults, 0);
  expect_inside_static_thresholds(rig, {0.5, 0, 1, 0, 0, 0}, "after the retarget");
  EXPECT_EQ(rig.supervisor.move_json()["retargets"], 1);
}

TEST(MoveSupervisorRetarget, ARefusedRetargetLeavesTheMoveAsItWas) {
  Rig rig;
  ASSERT_TRUE(rig.move_to({0, 0, 2, 0, 0, 0}).ok());
  rig.run_for(0.5);
  const std::uint64_t plans = rig.supervisor.plan_serial();
  auto refused = retarget(rig, {0, 0, 45, 0, 0, 0});  // z range is +-40 mm
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(rig.supervisor.phase(), Phase::executing);
  EXPECT_NEAR(rig.supervisor.target()->z, 2.0, 1e-12);
  EXPECT_EQ(rig.supervisor.counters().retargets, 0);
  EXPECT_EQ(rig.supervisor.plan_serial(), plans) << "the running plan was replaced";
  rig.sample();
  EXPECT_TRUE(rig.estimate.legs.any_moving()) << "the refused retarget stopped the legs";
  const auto out = rig.run(20);
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ(*out->new_state, DevState::ON) << out->status;
  expect_inside_static_thresholds(rig, {0, 0, 2, 0, 0, 0}, "the original target");
}

TEST(MoveSupervisorRetarget, NothingToRetargetWhileAStopBrakesOrAtRest) {
  Rig rig;
  EXPECT_FALSE(retarget(rig, {0, 0, 1, 0, 0, 0}).ok()) << "at rest: a move, not a retarget";
  ASSERT_TRUE(rig.move_to({0, 0, 2, 0, 0, 0}).ok());
  rig.run_for(0.5);
  ASSERT_TRUE(rig.clock.drive.stop().ok());
  rig.supervisor.request_stop(false);
  auto refused = retarget(rig, {0, 0, 1, 0, 0, 0});
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().reason, reason::kNotAllowed);
  EXPECT_EQ(rig.supervisor.phase(), Phase::stopping);
  const auto out = rig.run(5);
  ASSERT_TRUE(out.has_value());
  EXPECT_TRUE(contains(out->status, "stopped")) << out->status;
}

}  // namespace supervisor_test
}  // namespace hexapod::dev
