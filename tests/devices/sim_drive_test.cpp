// The simulator drive tells the supervisor where a planned move stands on the
// plan's own clock, however late the host reads it: a loaded machine must not
// look like a leg that falls behind.
#include <gtest/gtest.h>

#include <cmath>

#include "../kinematics/test_support.hpp"
#include "hexapod/devices/sim_drive.hpp"
#include "manual_clock_drive.hpp"
#include "hexapod/motion/planner.hpp"

namespace hexapod::dev {
namespace {

using test::m3;

constexpr double kSample = 1.0 / 1024;  // s, one controller sample

using test::ManualClockDrive;

motion::MovePlan plan_from_home(const LegReadings& at, std::array<double, 6> target_mm_deg,
                                std::array<int, 6> last_direction) {
  motion::PlanRequest request;
  request.backlash.last_direction = last_direction;
  request.motor_start_steps = at.motor_steps;
  motion::PlanResult r = motion::plan_move(m3(), kin::Pose{}, kin::pose_from_mm_deg(target_mm_deg), request);
  EXPECT_TRUE(r.ok());
  return r.plan;
}

// Reads at irregular, sometimes long, intervals (a host that stalls for 0.3 s) and
// checks that every reading's plan time is the simulated time since execute, and
// that the legs are where the plan says for that time.
void expect_plan_clock_follows(ManualClockDrive& d, const motion::MovePlan& plan) {
  const double start = d.now;
  ASSERT_TRUE(d.drive.execute(plan).ok());
  const double steps[] = {0.001, 0.3, 0.002, 0.05, 0.3, 0.01};
  int k = 0;
  while (d.now - start < plan.duration_s + 1.0) {
    d.now += steps[k++ % 6];
    const LegReadings r = d.read();
    ASSERT_TRUE(r.plan_time.has_value()) << "at " << d.now - start << " s into the plan";
    // A stage starts on the sample after the previous one ended (one sample per
    // change), and the controller's take-up profile, in whole steps/s and steps/s^2,
    // ends up to a few samples before the plan's exact one.
    const double slack = (1.0 + static_cast<double>(plan.cam_moves.size()) + 3.0) * kSample;
    EXPECT_NEAR(*r.plan_time, d.now - start, slack) << "at " << d.now - start << " s";
    const kin::LegVector reference = motion::sample(plan, *r.plan_time).leg_command_mm;
    for (int i = 0; i < 6; ++i)
      EXPECT_LT(std::abs(r.encoder[i] - reference[i]), m3().dynamic_thresholds.leg)
          << "leg " << i + 1 << " at " << *r.plan_time << " s of " << plan.duration_s << " s";
  }
  EXPECT_FALSE(d.read().any_moving());
}

TEST(SimDrivePlanClock, FollowsACamMoveReadLate) {
  ManualClockDrive d;
  const motion::MovePlan plan = plan_from_home(d.read(), {0, 0, 1, 0, 0, 0}, {1, 1, 1, 1, 1, 1});
  ASSERT_EQ(plan.take_up.duration_s, 0.0);
  expect_plan_clock_follows(d, plan);
}

TEST(SimDrivePlanClock, CountsTheBacklashTakeUpAsPartOfThePlan) {
  ManualClockDrive d;
  const motion::MovePlan plan = plan_from_home(d.read(), {0, 0, 1, 0, 0, 0}, {-1, -1, -1, -1, -1, -1});
  ASSERT_GT(plan.take_up.duration_s, 0.0);
  expect_plan_clock_follows(d, plan);
}

TEST(SimDrivePlanClock, EndsWithALegMoveOfItsOwn) {
  ManualClockDrive d;
  const motion::MovePlan plan = plan_from_home(d.read(), {0, 0, 0.2, 0, 0, 0}, {1, 1, 1, 1, 1, 1});
  ASSERT_TRUE(d.drive.execute(plan).ok());
  d.now += plan.duration_s + 0.5;
  EXPECT_TRUE(d.read().plan_time.has_value());
  // A point-to-point correction is not a plan: nothing to compare against.
  LegReadings at = d.read();
  ASSERT_TRUE(d.drive.move_legs(at.encoder, 1.0, 2.0).ok());
  EXPECT_FALSE(d.read().plan_time.has_value());
}

}  // namespace
}  // namespace hexapod::dev
