#pragma once
// Seeded sampling of reachable poses over the whole workspace of a configuration:
// uniform in every axis range, at the axis extremes, and just inside the leg-stroke
// boundary. Every pose it returns is one check_pose accepts.
#include <random>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/kinematics/workspace.hpp"

namespace hexapod::test {

class PoseSampler {
 public:
  enum class Kind { uniform, axis_extreme, stroke_boundary };

  PoseSampler(const config::HexapodConfig& config, std::uint64_t seed, kin::Vec3 pivot)
      : config_(config), pivot_(pivot), rng_(seed) {}

  // A reachable pose; `kind` cycles so that a third of the poses comes from each.
  kin::Pose next() {
    const Kind kind = static_cast<Kind>(count_++ % 3);
    for (;;) {
      kin::Pose pose;
      switch (kind) {
        case Kind::uniform: pose = uniform(); break;
        case Kind::axis_extreme: pose = axis_extreme(); break;
        case Kind::stroke_boundary: pose = stroke_boundary(); break;
      }
      if (kin::check_pose(config_.geometry, config_.workspace, pose, pivot_).reachable) return pose;
    }
  }

  kin::Pose uniform() {
    kin::PoseVector v;
    for (int a = 0; a < 6; ++a) v[a] = in_range(a, unit_(rng_));
    return kin::Pose::from_vector(v);
  }

  // Each coordinate at its minimum or maximum with probability 0.4, otherwise uniform.
  kin::Pose axis_extreme() {
    kin::PoseVector v;
    for (int a = 0; a < 6; ++a) {
      const double u = unit_(rng_);
      const auto& range = config_.workspace.axes[a];
      v[a] = u < 0.2 ? range.min : u < 0.4 ? range.max : in_range(a, unit_(rng_));
    }
    return kin::Pose::from_vector(v);
  }

  // Along a random ray from home, the last pose inside the axis ranges and the leg
  // strokes (bisection to 1e-12 of the ray), moved inwards by up to 1 um.
  kin::Pose stroke_boundary() {
    kin::PoseVector direction;
    for (int a = 0; a < 6; ++a) direction[a] = in_range(a, unit_(rng_));
    double inside = 0.0, outside = 4.0;  // ray parameter: direction * s
    if (within_limits(direction * outside)) return kin::Pose::from_vector(direction * outside);
    for (int i = 0; i < 42; ++i) {
      const double mid = 0.5 * (inside + outside);
      (within_limits(direction * mid) ? inside : outside) = mid;
    }
    const double scale = direction.head<3>().cwiseAbs().maxCoeff() + 350.0 * direction.tail<3>().cwiseAbs().maxCoeff();
    const double back = unit_(rng_) * 1e-3 / scale;  // up to about 1 um inwards
    return kin::Pose::from_vector(direction * std::max(0.0, inside - back));
  }

 private:
  double in_range(int axis, double u) const {
    const auto& range = config_.workspace.axes[axis];
    return range.min + u * (range.max - range.min);
  }

  // Axis ranges and strokes only: cheap enough for a bisection.
  bool within_limits(const kin::PoseVector& v) const {
    for (int a = 0; a < 6; ++a)
      if (v[a] < config_.workspace.axes[a].min || v[a] > config_.workspace.axes[a].max) return false;
    const kin::LegVector d = kin::leg_deltas(config_.geometry, kin::Pose::from_vector(v), pivot_);
    return (d.array() >= config_.geometry.stroke_min.array()).all() &&
           (d.array() <= config_.geometry.stroke_max.array()).all();
  }

  const config::HexapodConfig& config_;
  kin::Vec3 pivot_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> unit_{0.0, 1.0};
  long count_ = 0;
};

}  // namespace hexapod::test
