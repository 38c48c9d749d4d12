// The simulator drive through the shared plan sequencer: PVT moves one after the
// other (the controller's executed-segment count of the first must not hold the
// second back or overfill its buffer), and a stop during a cam that ends the move.
#include <gtest/gtest.h>

#include <cmath>

#include "../kinematics/test_support.hpp"
#include "hexapod/devices/sim_drive.hpp"
#include "manual_clock_drive.hpp"
#include "hexapod/motion/planner.hpp"

namespace hexapod::dev {
namespace {

using test::m3;

using test::ManualClockDrive;

motion::MovePlan plan_between(const LegReadings& at, std::array<double, 6> from, std::array<double, 6> to,
                              motion::ExecutionMode mode) {
  motion::PlanRequest request;
  request.mode = mode;
  request.backlash.last_direction = {1, 1, 1, 1, 1, 1};
  request.motor_start_steps = at.motor_steps;
  motion::PlanResult r = motion::plan_move(m3(), kin::pose_from_mm_deg(from), kin::pose_from_mm_deg(to), request);
  EXPECT_TRUE(r.ok());
  return r.plan;
}

void expect_legs_at(const LegReadings& r, const motion::MovePlan& plan) {
  for (int i = 0; i < 6; ++i)
    EXPECT_LT(std::abs(r.encoder[i] - plan.legs[static_cast<std::size_t>(i)].end_mm), m3().dynamic_thresholds.leg)
        << "leg " << i + 1;
}

TEST(SimDriveSequence, RunsPvtMovesOneAfterTheOther) {
  ManualClockDrive d;
  const std::array<double, 6> home{0, 0, 0, 0, 0, 0}, up{0, 0, 2, 0, 0, 0};
  const motion::MovePlan there = plan_between(d.read(), home, up, motion::ExecutionMode::pvt);
  ASSERT_EQ(there.mode, motion::ExecutionMode::pvt);
  ASSERT_TRUE(d.drive.execute(there).ok());
  d.now += there.duration_s + 0.5;
  LegReadings r = d.read();
  EXPECT_FALSE(r.any_moving());
  expect_legs_at(r, there);
  const motion::MovePlan back = plan_between(r, up, home, motion::ExecutionMode::pvt);
  ASSERT_TRUE(d.drive.execute(back).ok());
  d.now += back.duration_s + 0.5;
  r = d.read();
  EXPECT_FALSE(r.any_moving());
  expect_legs_at(r, back);
}

TEST(SimDriveSequence, AStopDuringACamEndsTheMove) {
  ManualClockDrive d;
  const motion::MovePlan plan = plan_between(d.read(), {0, 0, 0, 0, 0, 0}, {0, 0, 2, 0, 0, 0}, motion::ExecutionMode::ecam);
  ASSERT_TRUE(d.drive.execute(plan).ok());
  d.now += plan.duration_s / 2;
  EXPECT_TRUE(d.read().any_moving());
  ASSERT_TRUE(d.drive.stop().ok());
  d.now += 1.0;
  EXPECT_FALSE(d.read().any_moving());
  // A new move is accepted: the stopped one is over.
  const LegReadings r = d.read();
  EXPECT_TRUE(d.drive.move_legs(r.encoder, 1.0, 2.0).ok());
}

}  // namespace
}  // namespace hexapod::dev
