#pragma once
// What the trajectory tests build their requests from.
#include "hexapod/kinematics/pose.hpp"
#include "hexapod/motion/trajectory.hpp"

namespace hexapod::motion::test {

inline kin::Pose mm_deg(double x, double y, double z, double theta = 0, double phi = 0, double psi = 0) {
  return kin::pose_from_mm_deg({x, y, z, theta, phi, psi});
}

// A trajectory is run as PVT.
inline PlanRequest traj_request() {
  PlanRequest r;
  r.mode = ExecutionMode::pvt;
  return r;
}

inline TrajectoryTiming at_speed(double mm_s) {
  TrajectoryTiming t;
  t.speed_mm_s = mm_s;
  return t;
}

}  // namespace hexapod::motion::test
