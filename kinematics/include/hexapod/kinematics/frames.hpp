#pragma once
// Coordinate frames, as Symetrie's controllers define them.
//   M, the machine frame: fixed to the base, origin at the platform's home position.
//   P, the platform frame: moves with the plate; equal to M at home.
//   U, the user frame: a pose in M.     O, the object frame: a pose in P.
// The six axes are the pose of O in U:  T_UO = T_MU^-1 * T_MP * T_PO.
// Internally a platform pose is kept "about the pivot" (pose.hpp: the displacement of
// the platform point at the pivot, and R_MP), with the pivot at O's origin; this file
// converts between that and the axes. With U = O = (c, 0, 0, 0) the axes are exactly
// that internal pose: the pivot c of earlier versions is that special case.
#include "hexapod/kinematics/pose.hpp"
#include "hexapod/kinematics/types.hpp"

namespace hexapod::kin {

// A rigid transform: a point p of the inner frame is rotation * p + translation outside.
struct Transform {
  Mat3 rotation = Mat3::Identity();
  Vec3 translation = Vec3::Zero();

  // The transform whose rotation is the pose's R and whose translation is its x, y, z.
  static Transform from_pose(const Pose& pose);
  // Back: the pose whose rotation is this one (angles in (-pi, pi], theta in [-pi/2, pi/2]).
  Pose to_pose() const;
  Transform operator*(const Transform& inner) const;
  Transform inverse() const;
};

// theta, phi, psi of R = Rz(psi) * Ry(theta) * Rx(phi).
Vec3 angles_of(const Mat3& rotation);  // (theta, phi, psi), rad

struct Frames {
  Pose user;    // U in M (mm, rad)
  Pose object;  // O in P (mm, rad)

  // The point of the platform that rotations turn about: O's origin (mm, platform frame).
  Vec3 pivot() const { return Vec3(object.x, object.y, object.z); }
  bool operator==(const Frames&) const = default;
};

// T_MP of a pose about `pivot` (pose.hpp), and back.
Transform platform_in_machine(const Pose& about_pivot, const Vec3& pivot);
Pose pose_about(const Transform& platform_in_machine, const Vec3& pivot);

// The axes (O in U) of a platform pose about frames.pivot(), and back.
Pose axes_from_platform(const Frames& frames, const Pose& about_pivot);
Pose platform_from_axes(const Frames& frames, const Pose& axes);

// A change of the object frame expressed in O itself (Symetrie's MOVE_PTP mode 1, PI's
// MRT): the axes after moving by `delta` along and about O's own axes.
Pose move_in_object(const Pose& axes, const Pose& delta);

}  // namespace hexapod::kin
