// The inverse kinematics' fast path (scalar leg evaluation, inline sin/cos for
// |angle| <= pi/4) against the plain formula with libm and Eigen, and against a
// transcription of LinuxCNC's genhexkins (bench/peers/), on seeded random poses.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <random>

#include "hexapod/kinematics/forward.hpp"
#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/kinematics/jacobian.hpp"
#include "leg_evaluation.hpp"
#include "peers/genhexkins_peer.hpp"
#include "test_support.hpp"

namespace hexapod::kin {
namespace {

// HEXAPOD_FAST_PATH_CASES overrides the number of random cases (default 20000).
long case_count() {
  const char* text = std::getenv("HEXAPOD_FAST_PATH_CASES");
  return text ? std::atol(text) : 20000;
}

double ulps(double value, double reference) {
  if (value == reference) return 0;
  const double unit = std::ldexp(1.0, std::ilogb(reference) - 52);
  return std::fabs(value - reference) / unit;
}

TEST(FastPath, SinCosIsWithinOneUlpOfLibm) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> quarter(-detail::kPolynomialTrigLimit, detail::kPolynomialTrigLimit);
  std::uniform_real_distribution<double> small(-0.05, 0.05);  // a hexapod's angles
  double worst_sin = 0, worst_cos = 0;
  for (long n = 0; n < 10 * case_count(); ++n) {
    const double x = n % 2 ? quarter(rng) : small(rng);
    const detail::SinCos sc = detail::sin_cos(x);
    worst_sin = std::max(worst_sin, ulps(sc.sin, std::sin(x)));
    worst_cos = std::max(worst_cos, ulps(sc.cos, std::cos(x)));
  }
  EXPECT_LE(worst_sin, 1.0);
  EXPECT_LE(worst_cos, 1.0);
  for (double x : {0.0, 1e-300, -1e-12, detail::kPolynomialTrigLimit, -detail::kPolynomialTrigLimit}) {
    EXPECT_LE(ulps(detail::sin_cos(x).sin, std::sin(x)), 1.0) << x;
    EXPECT_LE(ulps(detail::sin_cos(x).cos, std::cos(x)), 1.0) << x;
  }
}

TEST(FastPath, SinCosBeyondAQuarterTurnIsLibms) {
  for (double x : {std::nextafter(detail::kPolynomialTrigLimit, 1.0), 1.2, -2.5, 10.0, 1e6}) {
    EXPECT_EQ(detail::sin_cos(x).sin, std::sin(x)) << x;
    EXPECT_EQ(detail::sin_cos(x).cos, std::cos(x)) << x;
  }
  EXPECT_TRUE(std::isnan(detail::sin_cos(std::nan("")).sin));
  EXPECT_TRUE(std::isnan(detail::sin_cos(INFINITY).cos));
}

// P_i = (x, y, z + h) + c + R (p_i - c) - b_i with R from three Eigen rotations and
// libm's sin and cos: the formula of docs/kinematics.md, nothing fused or expanded.
LegVector plain_leg_lengths(const Geometry& g, const Pose& p, const Vec3& pivot) {
  const Mat3 r = (Eigen::AngleAxisd(p.psi, Vec3::UnitZ()) * Eigen::AngleAxisd(p.theta, Vec3::UnitY()) *
                  Eigen::AngleAxisd(p.phi, Vec3::UnitX()))
                     .toRotationMatrix();
  LegVector lengths;
  for (int i = 0; i < kLegs; ++i)
    lengths[i] = (Vec3(p.x, p.y, p.z + g.home_height) + pivot + r * (g.plate_joints[i] - pivot) - g.base_joints[i]).norm();
  return lengths;
}

// Poses in and well beyond the M3's workspace: angles up to 0.035 rad (2 deg), 0.6
// and 1.2 rad (both sides of the polynomial's pi/4), pivots at the origin and off it.
struct Case {
  Pose pose;
  Vec3 pivot;
};
Case random_case(std::mt19937_64& rng, long n) {
  const double angle_range = n % 3 == 0 ? 0.035 : n % 3 == 1 ? 0.6 : 1.2;
  std::uniform_real_distribution<double> mm(-40, 40), angle(-angle_range, angle_range), centre(-150, 150);
  const Pose pose{mm(rng), mm(rng), mm(rng), angle(rng), angle(rng), angle(rng)};
  const Vec3 pivot = n % 2 ? Vec3(centre(rng), centre(rng), centre(rng)) : Vec3::Zero();
  return {pose, pivot};
}

TEST(FastPath, LegLengthsMatchThePlainFormula) {
  const Geometry& g = test::m3().geometry;
  std::mt19937_64 rng(20261217);
  double worst = 0;
  for (long n = 0; n < case_count(); ++n) {
    const Case c = random_case(rng, n);
    worst = std::max(worst, (leg_lengths(g, c.pose, c.pivot) - plain_leg_lengths(g, c.pose, c.pivot)).cwiseAbs().maxCoeff());
  }
  EXPECT_LE(worst, 1e-12);  // mm; legs of ~750 mm carry about 1e-13 mm per unit in the last place
}

TEST(FastPath, EveryEntryPointGivesTheSameBits) {
  const Geometry& g = test::m3().geometry;
  std::mt19937_64 rng(5);
  for (long n = 0; n < case_count() / 10; ++n) {
    const Case c = random_case(rng, n);
    const LegVector lengths = leg_lengths(g, c.pose, c.pivot);
    ASSERT_EQ(lengths, lengths_and_jacobian(g, c.pose, c.pivot).lengths) << n;
    ASSERT_EQ(leg_deltas(g, c.pose, c.pivot), LegVector(lengths - g.length_at_zero)) << n;
    const auto vectors = leg_vectors(g, c.pose, c.pivot);
    for (int i = 0; i < kLegs; ++i) ASSERT_NEAR(vectors[i].norm(), lengths[i], 1e-12) << n;
  }
}

namespace gk = peer::genhexkins;

TEST(FastPath, AgreesWithTheGenhexkinsPeer) {
  const Geometry& g = test::m3().geometry;
  std::mt19937_64 rng(1969);
  double worst = 0;
  for (long n = 0; n < case_count(); ++n) {
    const Case c = random_case(rng, n);
    double joints[gk::kStruts];
    ASSERT_EQ(gk::inverse(gk::from_hexapod(g, c.pivot), gk::from_hexapod(c.pose), joints), gk::ok);
    const LegVector lengths = leg_lengths(g, c.pose, c.pivot);
    for (int i = 0; i < kLegs; ++i) worst = std::max(worst, std::fabs(lengths[i] - joints[i]));
  }
  EXPECT_LE(worst, 1e-12);  // mm
}

TEST(FastPath, ForwardAgreesWithTheGenhexkinsPeer) {
  const auto& c = test::m3();
  std::mt19937_64 rng(1970);
  std::uniform_real_distribution<double> mm(-5, 5), angle(-0.03, 0.03);
  const gk::Geometry peer = gk::from_hexapod(c.geometry, c.pivot);
  for (long n = 0; n < case_count() / 20; ++n) {
    const Pose truth{mm(rng), mm(rng), mm(rng), angle(rng), angle(rng), angle(rng)};
    const LegVector lengths = leg_lengths(c.geometry, truth, c.pivot);
    const ForwardResult ours = forward(c.geometry, lengths, Pose{}, c.pivot);
    gk::Pose theirs{};
    ASSERT_EQ(gk::forward(peer, lengths.data(), theirs), gk::ok) << n;
    ASSERT_TRUE(ours.ok()) << n;
    const PoseVector d = ours.pose.vector() - gk::to_hexapod(theirs).vector();
    EXPECT_LE(d.head<3>().cwiseAbs().maxCoeff(), 1e-8) << n;   // mm
    EXPECT_LE(d.tail<3>().cwiseAbs().maxCoeff(), 1e-11) << n;  // rad
  }
}

}  // namespace
}  // namespace hexapod::kin
