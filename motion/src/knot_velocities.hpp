#pragma once
// The pose velocities at a trajectory's points: they decide the shape of the Hermite
// cubics between the points (motion::plan_trajectory). Each coordinate is treated on
// its own, as a function of time through the points' values.
#include <vector>

#include "hexapod/kinematics/pose.hpp"

namespace hexapod::motion::detail {

// Where a Hermite cubic on [0, 1] (values p0, p1; end slopes m0, m1 per unit of u,
// i.e. velocity x segment duration) has its extrema inside (0, 1): none, one or two u.
struct CubicExtrema {
  int count = 0;
  double u[2] = {0, 0};
};
CubicExtrema hermite_extrema(double p0, double p1, double m0, double m1);

// How far the cubic passes beyond [min(p0, p1), max(p0, p1)] (0 when it stays inside).
double hermite_overshoot(double p0, double p1, double m0, double m1);

// The velocities at the knots (points at `times`, s) with zero velocity at both ends.
// overshoot[a] is how far coordinate a may pass beyond the interval of the two points
// around it (mm, rad): 0 gives the shape-preserving (monotone) piecewise cubic; a
// larger value keeps the C2 spline's velocity at a knot where the segments beside it
// stay within, and blends it toward the monotone one where they do not; infinity
// gives the C2 spline itself. The velocity is continuous at every point in all cases.
std::vector<kin::PoseVector> knot_velocities(const std::vector<kin::PoseVector>& knots,
                                             const std::vector<double>& times, const kin::PoseVector& overshoot);

}  // namespace hexapod::motion::detail
