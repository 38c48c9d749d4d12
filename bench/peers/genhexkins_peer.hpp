#pragma once
// A peer to measure hexapod::kin against: LinuxCNC's generic hexapod kinematics
// (genhexkins, src/emc/kinematics/genhexkins.c), re-written in this project's words
// from its published algorithm, not copied:
//
// - inverse: R from roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll), posemath's
//   pmRpyMatConvert), then per strut: R times the platform joint, plus the
//   translation, minus the base joint, and its norm;
// - forward: Newton-Raphson from the caller's pose. Each iteration runs the inverse
//   at the estimate, builds the inverse Jacobian (row i: the strut's unit vector u_i,
//   then (R b_i) x u_i), solves it against the strut length errors by LU with partial
//   pivoting and subtracts the step from x, y, z and from roll, pitch, yaw (genhexkins
//   treats the angular-velocity step as an RPY step). It gives up past the iteration
//   limit or when the sum of the |length errors| exceeds the largest error.
//
// Compared alike with hexapod::kin::forward: it stops when the largest |length error|
// at the estimate is within the criterion, before a step (genhexkins stops on their
// sum, tested before the step it then takes: one step more), and it is compiled with
// the library's -fno-math-errno (bench/kinematics.cmake).
//
// Geometry lives in a value here (genhexkins keeps it in file statics), with
// genhexkins' meaning: base joints in the base frame, platform joints in the platform
// frame, the pose the platform origin's position and its roll, pitch, yaw.
//
// Where this peer is kinder than the original, so that being ahead of it means
// something: posemath's vector functions are inline here (in LinuxCNC they are calls
// into another library), the strut length is one square root (pmCartUnit and
// pmCartMag take one each), and forward solves the LU for the step instead of
// forming the inverse matrix (MatInvert) and multiplying.
#include <array>

#include "hexapod/kinematics/geometry.hpp"
#include "hexapod/kinematics/pose.hpp"

namespace peer::genhexkins {

inline constexpr int kStruts = 6;

struct Cartesian {
  double x = 0, y = 0, z = 0;
};

struct Pose {
  Cartesian tran;  // mm, platform origin in the base frame
  double a = 0;    // rad, roll about x
  double b = 0;    // rad, pitch about y
  double c = 0;    // rad, yaw about z
};

struct Geometry {
  std::array<Cartesian, kStruts> base;      // mm, base frame ("a" in genhexkins)
  std::array<Cartesian, kStruts> platform;  // mm, platform frame ("b" in genhexkins)
  double conv_criterion = 1e-9;             // mm, largest |strut length error| (genhexkins' default value, on the sum)
  int iter_limit = 120;                     // genhexkins' default
  double max_error = 500;                   // mm, sum of |strut length errors| taken as divergence
};

// 0 for an answer, negative for a failure, as genhexkins' functions return.
enum Status : int { ok = 0, strut_of_zero_length = -1, no_convergence = -2, iteration_limit = -5, bad_joint = -6 };

// Strut lengths (mm) of a pose; always ok.
int inverse(const Geometry& geometry, const Pose& pose, double joints[kStruts]);

// Pose of strut lengths, starting from `pose` (in: the seed, out: the answer).
// `iterations` receives the number of Newton steps taken.
int forward(const Geometry& geometry, const double joints[kStruts], Pose& pose, int* iterations = nullptr);

// The same hexapod and the same poses as hexapod::kin, in genhexkins' terms. Its
// platform frame is put at the pivot c, and the home height and c are moved into
// the base joints (b_i - (0, 0, h) - c), so that a pose's translation is exactly
// hexapod::kin's (x, y, z) and the leg lengths are the same numbers.
Geometry from_hexapod(const hexapod::kin::Geometry& geometry, const hexapod::kin::Vec3& pivot);
Pose from_hexapod(const hexapod::kin::Pose& pose);
hexapod::kin::Pose to_hexapod(const Pose& pose);

}  // namespace peer::genhexkins
