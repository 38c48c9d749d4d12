// Profiles against closed forms and against their own numerical derivatives.
#include <gtest/gtest.h>

#include <cmath>

#include "hexapod/motion/profile.hpp"

namespace hexapod::motion {
namespace {

// Central differences of position, to check velocity/acceleration independently.
void expect_consistent(const Profile& p, int samples = 4000) {
  const double T = p.duration();
  const double h = T * 1e-5;
  for (int k = 1; k < samples; ++k) {
    const double t = T * k / samples;
    const double v_fd = (p.position(t + h) - p.position(t - h)) / (2 * h);
    // (plus the difference's error at a kink of the velocity: up to peak acceleration x h)
    EXPECT_NEAR(p.velocity(t), v_fd, 1e-6 * (1 + p.peak_velocity()) + p.peak_acceleration() * h) << "t=" << t;
    const double a_fd = (p.velocity(t + h) - p.velocity(t - h)) / (2 * h);
    // Accelerations jump in a trapezoid: compare away from the switching instants.
    bool near_switch = false;
    for (int i = 1; i < p.phase_count; ++i) near_switch |= std::abs(t - p.phases[i].start_time) < 2 * h;
    if (!near_switch) {
      EXPECT_NEAR(p.acceleration(t), a_fd, 1e-5 * (1 + p.peak_acceleration())) << "t=" << t;
    }
  }
  EXPECT_DOUBLE_EQ(p.position(T), p.distance);
  EXPECT_NEAR(p.position(T * (1 - 1e-12)), p.distance, 1e-9 * p.distance);
  EXPECT_DOUBLE_EQ(p.position(0), 0);
  EXPECT_NEAR(p.velocity(T), 0, 1e-9 * (1 + p.peak_velocity()));
}

TEST(Trapezoid, ReachesSpeedWithTheClosedFormDuration) {
  // 4 mm at 0.9 mm/s, 2 mm/s^2: T = d/v + v/a.
  const Profile p = trapezoid_profile(4.0, 0.9, 2.0);
  EXPECT_NEAR(p.duration(), 4.0 / 0.9 + 0.9 / 2.0, 1e-12);
  EXPECT_NEAR(p.peak_velocity(), 0.9, 1e-12);
  EXPECT_NEAR(p.peak_acceleration(), 2.0, 1e-12);
  EXPECT_NEAR(p.peak_deceleration(), 2.0, 1e-12);
  expect_consistent(p);
}

TEST(Trapezoid, TriangleWhenTheSpeedIsNotReached) {
  // d < v^2/a: T = 2 sqrt(d/a), peak sqrt(a d).
  const Profile p = trapezoid_profile(0.1, 0.9, 2.0);
  EXPECT_NEAR(p.duration(), 2 * std::sqrt(0.1 / 2.0), 1e-12);
  EXPECT_NEAR(p.peak_velocity(), std::sqrt(0.2), 1e-12);
  expect_consistent(p);
}

TEST(Trapezoid, UnequalAccelerationAndBraking) {
  const Profile p = trapezoid_profile(3.0, 1.0, 2.0, 0.5);
  // 0.25 accelerating, 1 braking, the rest 1.75 at 1/s.
  EXPECT_NEAR(p.duration(), 0.5 + 2.0 + 1.75, 1e-12);
  EXPECT_NEAR(p.peak_deceleration(), 0.5, 1e-12);
  expect_consistent(p);
}

TEST(Trapezoid, NullDistance) {
  const Profile p = trapezoid_profile(0, 1, 1);
  EXPECT_EQ(p.duration(), 0);
  EXPECT_EQ(p.position(1), 0);
}

TEST(SCurve, RespectsEveryLimitAndIsContinuousInAcceleration) {
  for (double d : {1e-4, 0.01, 0.1, 1.0, 4.0, 40.0}) {
    const Profile p = s_curve_profile(d, 0.9, 2.0, 40.0);
    EXPECT_LE(p.peak_velocity(), 0.9 * (1 + 1e-12)) << d;
    EXPECT_LE(p.peak_acceleration(), 2.0 * (1 + 1e-12)) << d;
    EXPECT_LE(p.peak_jerk(), 40.0 * (1 + 1e-12)) << d;
    // Jerk-limited: acceleration is continuous, check it by sampling densely.
    const double T = p.duration();
    double previous = p.acceleration(0);
    for (int k = 1; k <= 20000; ++k) {
      const double a = p.acceleration(T * k / 20000);
      EXPECT_LE(std::abs(a - previous), 40.0 * T / 20000 * (1 + 1e-9) + 1e-12) << d;
      previous = a;
    }
    expect_consistent(p);
  }
}

TEST(SCurve, LongMoveHasTheClosedFormDuration) {
  // All limits reached: T = d/v + v/a + a/j.
  const Profile p = s_curve_profile(40.0, 0.9, 2.0, 40.0);
  EXPECT_NEAR(p.duration(), 40.0 / 0.9 + 0.9 / 2.0 + 2.0 / 40.0, 1e-10);
}

TEST(SCurve, ShortMoveIsPureJerk) {
  // Neither speed nor acceleration reached: d = 2 j tj^3, T = 4 tj.
  const double d = 1e-4, j = 40.0;
  const Profile p = s_curve_profile(d, 0.9, 2.0, j);
  EXPECT_NEAR(p.duration(), 4 * std::cbrt(d / (2 * j)), 1e-12);
}

TEST(FromDurations, LimitsFallWhenDurationsGrow) {
  const Profile a = trapezoid_from_durations(1.0, 0.2, 0.5, 0.3);
  const Profile b = trapezoid_from_durations(1.0, 0.25, 0.5, 0.3);
  EXPECT_LT(b.peak_velocity(), a.peak_velocity());
  EXPECT_LT(b.peak_acceleration(), a.peak_acceleration());
  EXPECT_LE(b.peak_deceleration(), a.peak_deceleration());
  EXPECT_NEAR(a.duration(), 1.0, 1e-12);
  const Profile c = s_curve_from_durations(1.0, 0.1, 0.2, 0.3);
  const Profile e = s_curve_from_durations(1.0, 0.11, 0.2, 0.3);
  EXPECT_LT(e.peak_jerk(), c.peak_jerk());
  EXPECT_LT(e.peak_acceleration(), c.peak_acceleration());
  EXPECT_LT(e.peak_velocity(), c.peak_velocity());
  expect_consistent(c);
  const SCurveDurations back = s_curve_durations(c);
  EXPECT_NEAR(back.jerk_s, 0.1, 1e-15);
  EXPECT_NEAR(back.constant_acceleration_s, 0.2, 1e-15);
  EXPECT_NEAR(back.cruise_s, 0.3, 1e-15);
}

TEST(Scaling, TimeAndDistance) {
  const Profile p = trapezoid_profile(2.0, 1.0, 3.0);
  const Profile slow = p.time_scaled(2.0);
  EXPECT_NEAR(slow.duration(), 2 * p.duration(), 1e-12);
  EXPECT_NEAR(slow.position(2 * 0.7), p.position(0.7), 1e-12);
  EXPECT_NEAR(slow.peak_acceleration(), p.peak_acceleration() / 4, 1e-12);
  const Profile big = p.distance_scaled(1000.0);
  EXPECT_NEAR(big.position(0.7), 1000 * p.position(0.7), 1e-9);
  EXPECT_NEAR(big.distance, 2000.0, 1e-12);
}

TEST(RestToRest, ThesisBounds) {
  // The spec's lower bounds at 0.9 mm/s and 2 mm/s^2 come from single-leg trapezoids;
  // here only the shapes: the leg changes are computed elsewhere.
  EXPECT_NEAR(rest_to_rest_time(ProfileKind::trapezoid, -4.0, 0.9, 2.0, 0), 4.0 / 0.9 + 0.45, 1e-12);
  EXPECT_GT(rest_to_rest_time(ProfileKind::s_curve, 4.0, 0.9, 2.0, 40.0),
            rest_to_rest_time(ProfileKind::trapezoid, 4.0, 0.9, 2.0, 0));
}

}  // namespace
}  // namespace hexapod::motion
