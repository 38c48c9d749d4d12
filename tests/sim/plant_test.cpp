// The plant against physics: steps move the rotor, backlash is a dead band, the
// encoder quantises the true leg travel, switches open beyond their positions,
// faults do what they say, the pose is the forward kinematics of the legs.
#include <gtest/gtest.h>

#include <cmath>

#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/sim/plant.hpp"
#include "sim_test_support.hpp"

namespace hexapod::sim {
namespace {

using test::kCountsPerMm;
using test::kStepsPerMm;
using test::m3;

constexpr double kDt = 1.0 / 1024.0;

// Moves leg `leg` by `steps` microsteps, ramping up by 4 steps per tick (within
// the rotor's start/stop rate) to `rate` steps per tick; the other legs stand still.
void move(Plant& plant, int leg, std::int64_t steps, std::int64_t rate = 50) {
  std::int64_t speed = 0;
  while (steps != 0) {
    speed = std::min(rate, speed + 4);
    std::array<std::int64_t, kLegs> inc{};
    const std::int64_t n = steps > 0 ? std::min(speed, steps) : std::max(-speed, steps);
    inc[static_cast<std::size_t>(leg)] = n;
    plant.tick(inc, kDt);
    steps -= n;
  }
  plant.tick({}, kDt);
}

TEST(Plant, UnhomedEncoderStartsAtZeroWhereverTheLegIs) {
  PlantStart start;
  start.leg_deltas = LegVector::Constant(3.0);
  Plant plant(m3(), {}, start);
  for (int i = 0; i < kLegs; ++i) {
    EXPECT_EQ(plant.leg(i).encoder_counts, 0);
    EXPECT_DOUBLE_EQ(plant.leg(i).delta, 3.0);
  }
}

TEST(Plant, HomedEncoderReadsTheLegDeltaInTenthsOfAMicron) {
  PlantStart start;
  start.leg_deltas << 1.23456, -2.0, 0.0, 0.00004, 0.00006, -47.0;
  start.homed = true;
  Plant plant(m3(), {}, start);
  EXPECT_EQ(plant.leg(0).encoder_counts, 12346);
  EXPECT_EQ(plant.leg(1).encoder_counts, -20000);
  EXPECT_EQ(plant.leg(3).encoder_counts, 0);   // 0.4 counts
  EXPECT_EQ(plant.leg(4).encoder_counts, 1);   // 0.6 counts
  EXPECT_EQ(plant.leg(5).encoder_counts, -470000);
}

TEST(Plant, StepsInTheDirectionOfTheLastMotionMoveTheLegOneToOne) {
  Plant plant(m3());  // backlash side +1: the rotor already leads the nut outward
  move(plant, 0, 200000);  // 1 mm
  EXPECT_NEAR(plant.leg(0).delta, 1.0, 1e-9);
  EXPECT_EQ(plant.leg(0).encoder_counts, 10000);
  EXPECT_EQ(plant.leg(0).lost_steps_total, 0);
}

TEST(Plant, ReversingTakesUpTheBacklashBeforeTheNutMoves) {
  Plant plant(m3());
  const double backlash = m3().legs.backlash[2];  // 5.7 um
  const auto band_steps = static_cast<std::int64_t>(std::llround(backlash * kStepsPerMm));
  move(plant, 2, 20000);
  const double before = plant.leg(2).delta;
  move(plant, 2, -(band_steps - 10));  // inside the dead band
  EXPECT_NEAR(plant.leg(2).delta, before, 1e-12);
  move(plant, 2, -20000);  // 0.1 mm more: the nut follows, short by the backlash
  EXPECT_NEAR(plant.leg(2).delta, before - (20000 + band_steps - 10) / kStepsPerMm + backlash, 1e-5);
  // So the encoder shows the lost motion: commanded 0.1 mm + band, moved 0.1 mm - 10 steps.
  EXPECT_NEAR(before - plant.leg(2).delta, 0.1 - 10 / kStepsPerMm, 1e-5);
}

TEST(Plant, IndexMarkLatchesTheEncoderCountOfItsPosition) {
  PlantStart start;
  start.leg_deltas = LegVector::Constant(-46.5);
  start.homed = true;
  Plant plant(m3(), {}, start);
  bool seen = false;
  for (int t = 0; t < 20000 && !seen; ++t) {
    std::array<std::int64_t, kLegs> inc{};
    inc[1] = 40;
    plant.tick(inc, kDt);
    if (plant.leg(1).index_crossed) {
      seen = true;
      const double index = m3().legs.index_position[1];
      EXPECT_EQ(plant.leg(1).index_latch_counts, std::llround(index * kCountsPerMm));
      EXPECT_GE(plant.leg(1).delta, index);
      EXPECT_LT(plant.leg(1).delta - index, 40 / kStepsPerMm + 1e-12);
    }
  }
  EXPECT_TRUE(seen);
}

TEST(Plant, NormallyClosedSwitchesOpenBeyondTheirPositions) {
  PlantStart start;
  start.leg_deltas << -47.6, 47.6, 0, -47.4, 47.4, 0;
  Plant plant(m3(), {}, start);
  EXPECT_TRUE(plant.leg(0).reverse_switch_open);
  EXPECT_FALSE(plant.leg(0).forward_switch_open);
  EXPECT_TRUE(plant.leg(1).forward_switch_open);
  EXPECT_FALSE(plant.leg(2).reverse_switch_open);
  EXPECT_FALSE(plant.leg(2).forward_switch_open);
  EXPECT_FALSE(plant.leg(3).reverse_switch_open);
  EXPECT_FALSE(plant.leg(4).forward_switch_open);
  plant.faults(2).forward_switch_wire_broken = true;
  plant.refresh_sensors(2);
  EXPECT_TRUE(plant.leg(2).forward_switch_open);  // a broken wire reads as a tripped switch
  EXPECT_FALSE(plant.leg(2).reverse_switch_open);
}

TEST(Plant, MissedStepsAreLostExactly) {
  Plant plant(m3());
  plant.inject_missed_steps(3, 1234);
  move(plant, 3, 100000);
  EXPECT_EQ(plant.leg(3).rotor_steps - std::llround(m3().legs.backlash[3] / 2 * kStepsPerMm), 100000 - 1234);
  EXPECT_EQ(plant.leg(3).lost_steps_total, 1234);
  EXPECT_EQ(plant.faults(3).missed_steps_pending, 0);
}

TEST(Plant, StalledLegDoesNotMove) {
  Plant plant(m3());
  plant.faults(4).stalled = true;
  move(plant, 4, 50000);
  EXPECT_DOUBLE_EQ(plant.leg(4).delta, 0.0);
  EXPECT_EQ(plant.leg(4).encoder_counts, 0);
  EXPECT_EQ(plant.leg(4).lost_steps_total, 50000);
}

TEST(Plant, SlippingIsDeterministicForASeed) {
  PlantOptions options;
  options.seed = 42;
  Plant a(m3(), options), b(m3(), options);
  a.faults(0).slip_probability = 0.01;
  b.faults(0).slip_probability = 0.01;
  move(a, 0, 100000);
  move(b, 0, 100000);
  EXPECT_EQ(a.leg(0).rotor_steps, b.leg(0).rotor_steps);
  // About 1% lost (binomial, 1000 +- 3 sigma ~ 95).
  EXPECT_NEAR(static_cast<double>(a.leg(0).lost_steps_total), 1000.0, 150.0);
}

TEST(Plant, EncoderThatStopsCountingLosesTheTravelInBetween) {
  Plant plant(m3());
  move(plant, 5, 20000);  // 0.1 mm: 1000 counts
  EXPECT_EQ(plant.leg(5).encoder_counts, 1000);
  plant.faults(5).encoder_stopped = true;
  move(plant, 5, 20000);
  EXPECT_EQ(plant.leg(5).encoder_counts, 1000);
  plant.faults(5).encoder_stopped = false;
  move(plant, 5, 20000);
  EXPECT_EQ(plant.leg(5).encoder_counts, 2000);
  EXPECT_NEAR(plant.leg(5).delta, 0.3, 1e-9);
}

TEST(Plant, StepsBeyondThePullOutSpeedAreLost) {
  Plant plant(m3());
  // 0.9 mm/s is 175.8 steps per tick; command 400 per tick, ramped gently.
  std::int64_t commanded = 0;
  for (int t = 0; t < 2000; ++t) {
    std::array<std::int64_t, kLegs> inc{};
    inc[0] = std::min<std::int64_t>(400, t);
    commanded += inc[0];
    plant.tick(inc, kDt);
  }
  const LegState& leg = plant.leg(0);
  EXPECT_GT(leg.lost_steps_total, 0);
  EXPECT_EQ(leg.commanded_steps_total, commanded);
  EXPECT_LE(leg.delta * kStepsPerMm, 177.0 * 2000);
}

TEST(Plant, ScrewErrorShowsInTheTrueLegAndTheEncoder) {
  PlantOptions options;
  options.screw_error_amplitude = LegVector::Constant(0.001);  // 1 um
  options.screw_error_period = LegVector::Constant(0.4);
  Plant plant(m3(), options);
  move(plant, 0, 20000);  // nut at 0.1 mm: a quarter period
  EXPECT_NEAR(plant.leg(0).delta, 0.1 + 0.001, 1e-9);
  EXPECT_EQ(plant.leg(0).encoder_counts, 1010);
}

TEST(Plant, TruePoseIsTheForwardKinematicsOfTheLegs) {
  const kin::Pose pose = kin::pose_from_mm_deg({4, -2, 3, 0.5, -0.3, 1.0});
  Plant plant(m3(), {}, PlantStart::from_pose(m3(), pose, true));
  const kin::ForwardResult& truth = plant.true_pose();
  ASSERT_TRUE(truth.ok());
  EXPECT_NEAR(truth.pose.x, pose.x, 1e-7);
  EXPECT_NEAR(truth.pose.y, pose.y, 1e-7);
  EXPECT_NEAR(truth.pose.z, pose.z, 1e-7);
  EXPECT_NEAR(truth.pose.theta, pose.theta, 1e-9);
  EXPECT_NEAR(truth.pose.phi, pose.phi, 1e-9);
  EXPECT_NEAR(truth.pose.psi, pose.psi, 1e-9);
  // And the spec's reference: z = 4 mm lengthens every leg by ~3.8268 mm.
  Plant up(m3(), {}, PlantStart::from_pose(m3(), kin::Pose{0, 0, 4, 0, 0, 0}, true));
  EXPECT_NEAR(up.leg(0).delta, 3.826794971, 1e-6);
  EXPECT_NEAR(up.leg(1).delta, 3.825551150, 1e-6);
}

}  // namespace
}  // namespace hexapod::sim
