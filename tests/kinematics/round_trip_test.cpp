// FK(IK(p)) == p over the whole reachable workspace, from a cold seed (home) and from
// a warm seed (a pose a few micrometres away, the FK worker's case).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "hexapod/kinematics/forward.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "pose_sampler.hpp"
#include "test_support.hpp"

namespace hexapod::kin {
namespace {

constexpr double kTranslationTolerance = 1e-6;  // mm: 1 nm
constexpr double kAngleTolerance = 1e-9;        // rad: 1 nrad

// HEXAPOD_ROUND_TRIP_POSES overrides the case count (at least 100000 by default).
long pose_count(long fallback) {
  const char* text = std::getenv("HEXAPOD_ROUND_TRIP_POSES");
  return text ? std::atol(text) : fallback;
}

struct Errors {
  double translation = 0;  // mm
  double angle = 0;        // rad
};
Errors difference(const Pose& a, const Pose& b) {
  const PoseVector d = a.vector() - b.vector();
  return {d.head<3>().cwiseAbs().maxCoeff(), d.tail<3>().cwiseAbs().maxCoeff()};
}

struct Coverage {
  PoseVector lowest = PoseVector::Constant(1e300), highest = PoseVector::Constant(-1e300);
  LegVector lowest_delta = LegVector::Constant(1e300), highest_delta = LegVector::Constant(-1e300);
  long near_stroke_limit = 0;  // poses with a leg within 10 um of its stroke limit
};

void round_trips(const Vec3& pivot, long count, std::uint64_t seed) {
  const auto& c = test::m3();
  const Geometry& g = c.geometry;
  test::PoseSampler sampler(c, seed, pivot);
  std::mt19937_64 rng(seed + 1);
  std::uniform_real_distribution<double> um(-10e-3, 10e-3), urad(-10e-6, 10e-6);
  Coverage coverage;
  Errors worst_cold, worst_warm;
  long failures = 0, cold_iterations = 0, warm_iterations = 0;
  for (long n = 0; n < count; ++n) {
    const Pose truth = sampler.next();
    const LegVector lengths = leg_lengths(g, truth, pivot);
    const LegVector deltas = lengths - g.length_at_zero;
    const Pose warm_seed{truth.x + um(rng), truth.y + um(rng), truth.z + um(rng),
                         truth.theta + urad(rng), truth.phi + urad(rng), truth.psi + urad(rng)};
    const ForwardResult cold = forward(g, lengths, Pose{}, pivot);
    const ForwardResult warm = forward(g, lengths, warm_seed, pivot);
    for (const auto* r : {&cold, &warm}) {
      const Errors e = difference(r->pose, truth);
      Errors& worst = r == &cold ? worst_cold : worst_warm;
      worst.translation = std::max(worst.translation, e.translation);
      worst.angle = std::max(worst.angle, e.angle);
      if (!r->ok() || e.translation > kTranslationTolerance || e.angle > kAngleTolerance) {
        if (++failures <= 5)
          ADD_FAILURE() << (r == &cold ? "cold" : "warm") << " seed, pose " << truth.vector().transpose()
                        << ": status " << to_string(r->status) << ", residual " << r->residual << " mm, error "
                        << e.translation << " mm / " << e.angle << " rad";
      }
    }
    cold_iterations = std::max<long>(cold_iterations, cold.iterations);
    warm_iterations = std::max<long>(warm_iterations, warm.iterations);
    coverage.lowest = coverage.lowest.cwiseMin(truth.vector());
    coverage.highest = coverage.highest.cwiseMax(truth.vector());
    coverage.lowest_delta = coverage.lowest_delta.cwiseMin(deltas);
    coverage.highest_delta = coverage.highest_delta.cwiseMax(deltas);
    if (((deltas - g.stroke_min).minCoeff() < 0.01) || ((g.stroke_max - deltas).minCoeff() < 0.01))
      ++coverage.near_stroke_limit;
  }
  EXPECT_EQ(failures, 0);
  std::printf("%ld poses, pivot (%g, %g, %g): worst cold %.3g mm %.3g rad (%ld steps), warm %.3g mm %.3g rad "
              "(%ld steps), %ld near a stroke limit\n",
              count, pivot.x(), pivot.y(), pivot.z(), worst_cold.translation, worst_cold.angle, cold_iterations,
              worst_warm.translation, worst_warm.angle, warm_iterations, coverage.near_stroke_limit);

  // The samples span the whole workspace: every axis reaches both ends of its range,
  // the legs use their whole stroke, and thousands of poses sit on the stroke
  // boundary (most rays from home leave the axis box before a leg runs out, so
  // about 5% of all samples end up within 10 um of a stroke limit).
  for (int a = 0; a < 6; ++a) {
    EXPECT_EQ(coverage.lowest[a], c.workspace.axes[a].min) << kAxisNames[a];
    EXPECT_EQ(coverage.highest[a], c.workspace.axes[a].max) << kAxisNames[a];
  }
  for (int i = 0; i < kLegs; ++i) {
    EXPECT_LT(coverage.lowest_delta[i], g.stroke_min[i] + 0.01) << "leg " << i + 1;
    EXPECT_GT(coverage.highest_delta[i], g.stroke_max[i] - 0.01) << "leg " << i + 1;
  }
  EXPECT_GT(coverage.near_stroke_limit, count / 40);
}

TEST(RoundTrip, WholeWorkspaceColdAndWarmSeeds) { round_trips(Vec3::Zero(), pose_count(100000), 20140522); }

// A mirror rotates about the centre of its surface, above the plate.
TEST(RoundTrip, WholeWorkspaceAboutAPivot) { round_trips(Vec3(15.0, -40.0, 120.0), pose_count(100000) / 5, 7); }

TEST(RoundTrip, PureNewtonWithoutJacobianReuse) {
  const Geometry& g = test::m3().geometry;
  ForwardOptions newton;
  newton.jacobian_reuse_distance = 0;
  test::PoseSampler sampler(test::m3(), 99, Vec3::Zero());
  for (int n = 0; n < 2000; ++n) {
    const Pose truth = sampler.next();
    const ForwardResult r = forward(g, leg_lengths(g, truth), Pose{}, Vec3::Zero(), newton);
    ASSERT_TRUE(r.ok()) << to_string(r.status);
    const Errors e = difference(r.pose, truth);
    EXPECT_LE(e.translation, kTranslationTolerance);
    EXPECT_LE(e.angle, kAngleTolerance);
  }
}

TEST(RoundTrip, FromDeltasMatchesFromLengths) {
  const Geometry& g = test::m3().geometry;
  const Pose truth = pose_from_mm_deg({3, -2, 10, 0.5, -1, 1.5});
  const ForwardResult r = forward_from_deltas(g, leg_deltas(g, truth), Pose{});
  ASSERT_TRUE(r.ok());
  EXPECT_LE(difference(r.pose, truth).translation, kTranslationTolerance);
  EXPECT_LE(difference(r.pose, truth).angle, kAngleTolerance);
  EXPECT_LE(r.residual, ForwardOptions{}.tolerance);
}

}  // namespace
}  // namespace hexapod::kin
