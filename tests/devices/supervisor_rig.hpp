#pragma once
// The move supervisor alone on the simulator drive turned by hand (issue 25): the rig
// that move_supervisor_test.cpp and move_supervisor_retarget_test.cpp step as the
// device's worker does, and the physics their expectations come from.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "../kinematics/test_support.hpp"
#include "hexapod/devices/estimator.hpp"
#include "hexapod/devices/move_supervisor.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "manual_clock_drive.hpp"

namespace hexapod::dev {
namespace supervisor_test {

constexpr double kWallEpoch = 1.7e9;  // s since the Unix epoch at drive time 0

inline bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

inline SimDriveSpec started(bool homed, std::array<double, 6> pose_mm_deg = {}) {
  SimDriveSpec spec;
  spec.start_homed = homed;
  spec.start_pose_mm_deg = pose_mm_deg;
  return spec;
}

// The supervisor over a drive on a hand-turned clock, stepped as the device steps it.
struct Rig {
  const config::HexapodConfig& config;
  test::ManualClockDrive clock;
  double time_scale = 1;  // drive s per wall-clock s (an emulator at --time-scale)
  Estimator estimator;
  SupervisorOptions options;
  MoveSupervisor supervisor;
  DevState state = DevState::ON;  // the device's state, as the outcomes leave it
  Estimate estimate;
  std::vector<std::pair<double, std::string>> progress;  // drive time (s), status text

  explicit Rig(const config::HexapodConfig& c = test::m3(), SimDriveSpec spec = started(true), double scale = 1)
      : config(c),
        clock(c, spec),
        time_scale(scale),
        estimator(c.geometry, c.pivot),
        supervisor(c, clock.drive, options) {
    sample();
    state = clock.drive.positions_known() ? DevState::ON : DevState::STANDBY;
  }

  double now() const { return clock.now; }
  const Estimate& sample() {
    estimate = estimator.update(clock.read(), kWallEpoch + clock.now / time_scale);
    return estimate;
  }
  SupervisorOutcome tick(double dt) {
    clock.now += dt;
    sample();
    SupervisorOutcome out = supervisor.step(estimate, state);
    if (out.new_state) state = *out.new_state;
    if (out.progress) progress.emplace_back(clock.now, *out.progress);
    return out;
  }
  // The device's supervision period while anything moves.
  double period() const { return 1.0 / supervisor.supervision_rate_hz(); }
  // Steps until a transition, at most `limit_s` of drive time; nothing when none came.
  std::optional<SupervisorOutcome> run(double limit_s, double dt = 0) {
    if (dt <= 0) dt = period();
    const double end = clock.now + limit_s;
    while (clock.now < end) {
      SupervisorOutcome out = tick(dt);
      if (out.new_state) return out;
    }
    return std::nullopt;
  }
  // Steps for `seconds` of drive time; fails the test on any transition.
  void run_for(double seconds) {
    const double end = clock.now + seconds;
    while (clock.now < end) {
      const SupervisorOutcome out = tick(period());
      ASSERT_FALSE(out.new_state) << "at " << clock.now << " s: " << out.status;
    }
  }
  // After `after_s` of the move begun, `fault` on leg `leg` (0-based): the next transition.
  std::optional<SupervisorOutcome> inject_and_run(double after_s, const std::string& fault, int leg, double value) {
    run_for(after_s);
    EXPECT_TRUE(clock.drive.inject_fault(fault, leg, value).ok());
    return run(20);
  }
  Result<MoveStart> move_to(const std::array<double, 6>& target_mm_deg) {
    auto r = supervisor.start_move(estimate, kin::pose_from_mm_deg(target_mm_deg), kin::Vec3::Zero(),
                                   config.legs.max_speed, config.legs.max_acceleration);
    if (r) state = DevState::MOVING;
    return r;
  }
  bool legs_at_rest() {
    sample();
    return !estimate.legs.any_moving();
  }
};

// The shortest time a leg can travel `distance` (mm) from rest to rest at the speed and
// acceleration limits: any plan takes at least this (jerk limits and take-up add to it).
inline double trapezoid_lower_bound(double distance, const config::LegDrive& legs) {
  const double v = legs.max_speed, a = legs.max_acceleration;
  return distance >= v * v / a ? distance / v + v / a : 2 * std::sqrt(distance / a);
}

inline double longest_leg_travel(const config::HexapodConfig& c, const kin::Pose& from, const kin::Pose& to) {
  return (kin::leg_deltas(c.geometry, to) - kin::leg_deltas(c.geometry, from)).cwiseAbs().maxCoeff();
}

// The encoders' pose, the plant's true pose and every leg inside the static thresholds
// of `target` (one encoder count of quantisation on the legs, as the thesis allows).
inline void expect_inside_static_thresholds(Rig& rig, const std::array<double, 6>& target_mm_deg, const std::string& what) {
  const kin::Pose target = kin::pose_from_mm_deg(target_mm_deg);
  const config::Thresholds& t = rig.config.static_thresholds;
  const std::optional<kin::Pose> truth = rig.clock.drive.true_pose();
  ASSERT_TRUE(truth.has_value()) << what;
  for (int a = 0; a < 6; ++a) {
    EXPECT_NEAR(rig.estimate.pose.vector()[a], target.vector()[a], t.pose[a]) << what << ": " << kin::kAxisNames[a];
    EXPECT_NEAR(truth->vector()[a], target.vector()[a], t.pose[a]) << what << ": true " << kin::kAxisNames[a];
  }
  const LegVector legs = kin::leg_deltas(rig.config.geometry, target);
  const double count = 1.0 / rig.config.legs.encoder_counts_per_mm;
  for (int i = 0; i < 6; ++i)
    EXPECT_NEAR(rig.estimate.legs.encoder[i], legs[i], t.leg + 0.5 * count) << what << ": leg " << i + 1;
}

}  // namespace supervisor_test
}  // namespace hexapod::dev
