#include "hexapod/devices/estimator.hpp"

#include <chrono>

namespace hexapod::dev {

Estimator::Estimator(const kin::Geometry& geometry, kin::Vec3 pivot) : geometry_(geometry), pivot_(pivot) {}

void Estimator::set_pivot(const kin::Vec3& pivot) {
  pivot_ = pivot;
  seed_ = kin::Pose{};
}

void Estimator::reseed(const kin::Pose& seed) { seed_ = seed; }

Estimate Estimator::update(const LegReadings& legs, double wall_time) {
  Estimate e;
  e.wall_time = wall_time;
  e.legs = legs;
  const auto started = std::chrono::steady_clock::now();
  kin::ForwardResult fk = kin::forward_from_deltas(geometry_, legs.encoder, seed_, pivot_);
  if (!fk.ok() && !(seed_ == kin::Pose{})) {
    // A stale seed (after a jump in the readings) must not cost the estimate: retry cold.
    fk = kin::forward_from_deltas(geometry_, legs.encoder, kin::Pose{}, pivot_);
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  e.status = fk.status;
  e.iterations = fk.iterations;
  e.residual = fk.residual;
  e.solve_seconds = seconds;
  if (fk.ok()) {
    e.pose = fk.pose;
    seed_ = fk.pose;
  } else {
    ++stats_.failures;
  }
  ++stats_.solves;
  stats_.last_solve_seconds = seconds;
  if (seconds > stats_.max_solve_seconds) stats_.max_solve_seconds = seconds;
  constexpr double kSmoothing = 0.01;
  stats_.mean_solve_seconds += kSmoothing * (seconds - stats_.mean_solve_seconds);
  if (last_wall_time_ > 0 && wall_time > last_wall_time_) {
    // The mean of the periods, not of their reciprocals (which a late sample or two
    // would not pull down, and an early one would inflate).
    const double period = wall_time - last_wall_time_;
    mean_period_ = mean_period_ == 0 ? period : mean_period_ + kSmoothing * (period - mean_period_);
    stats_.rate_hz = 1.0 / mean_period_;
  }
  last_wall_time_ = wall_time;
  return e;
}

}  // namespace hexapod::dev
