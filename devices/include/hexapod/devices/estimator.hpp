#pragma once
// The state estimate: forward kinematics of the leg encoders, warm-started from
// the last good pose, with the solver's status and cost kept for diagnostics.
#include <cstdint>

#include "hexapod/devices/drive.hpp"
#include "hexapod/kinematics/forward.hpp"

namespace hexapod::dev {

struct Estimate {
  double wall_time = 0;               // s since the Unix epoch, when the legs were sampled
  LegReadings legs;                   // what the drive reported
  kin::Pose pose;                     // mm, rad; meaningful when valid()
  kin::ForwardStatus status = kin::ForwardStatus::invalid_input;
  int iterations = 0;                 // Newton steps of this solve
  double residual = 0;                // mm, largest leg residual
  double solve_seconds = 0;           // s, CPU time of this solve
  bool valid() const { return status == kin::ForwardStatus::converged; }
};

struct EstimatorStats {
  std::uint64_t solves = 0;
  std::uint64_t failures = 0;          // solves that did not converge
  double last_solve_seconds = 0;       // s
  double max_solve_seconds = 0;        // s, since the last reset
  double mean_solve_seconds = 0;       // s, exponential mean
  double rate_hz = 0;                  // achieved estimate rate (exponential mean)
};

class Estimator {
 public:
  Estimator(const kin::Geometry& geometry, kin::Vec3 pivot);

  // Solves for `legs`; a failure keeps the last good pose as the next seed.
  Estimate update(const LegReadings& legs, double wall_time);
  void set_pivot(const kin::Vec3& pivot);  // the next solve re-seeds from home
  void reseed(const kin::Pose& seed);
  const EstimatorStats& stats() const { return stats_; }

 private:
  const kin::Geometry& geometry_;
  kin::Vec3 pivot_;
  kin::Pose seed_;
  EstimatorStats stats_;
  double last_wall_time_ = 0;
  double mean_period_ = 0;  // s, exponential mean of the sampling period
};

}  // namespace hexapod::dev
