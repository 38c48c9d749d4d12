// The velocities at a trajectory's points: the clamped C2 spline's, the monotone
// (shape-preserving) piecewise cubic's, and a blend of the two within an overshoot.
#include "knot_velocities.hpp"

#include <algorithm>
#include <cmath>

namespace hexapod::motion::detail {

namespace {

constexpr int kBlendPasses = 8;  // passes over the segments before an axis falls back to monotone
constexpr int kBisections = 40;  // halvings of a segment's blend (2^-40 of the C2 spline's share)

// The C2 cubic spline through (times[j], knots[j]) with zero velocity at both ends:
// h_j m_{j-1} + 2 (h_{j-1} + h_j) m_j + h_{j-1} m_{j+1} = 3 (h_j d_{j-1} + h_{j-1} d_j)
// at every inner knot, d the chords' slopes, m_0 = m_{n-1} = 0. Solved by the Thomas
// algorithm (the system is diagonally dominant).
std::vector<kin::PoseVector> clamped_spline(const std::vector<kin::PoseVector>& knots,
                                            const std::vector<double>& times) {
  const int n = int(knots.size());
  std::vector<kin::PoseVector> velocities(n, kin::PoseVector::Zero());
  if (n < 3) return velocities;
  std::vector<double> upper(n, 0.0);
  std::vector<kin::PoseVector> rhs(n, kin::PoseVector::Zero());
  for (int j = 1; j + 1 < n; ++j) {
    const double h0 = times[j] - times[j - 1], h1 = times[j + 1] - times[j];
    const kin::PoseVector d0 = (knots[j] - knots[j - 1]) / h0, d1 = (knots[j + 1] - knots[j]) / h1;
    const double lower = j > 1 ? h1 : 0.0;
    const double diagonal = 2 * (h0 + h1) - lower * upper[j - 1];
    upper[j] = (j + 2 < n ? h0 : 0.0) / diagonal;
    rhs[j] = (3 * (h1 * d0 + h0 * d1) - lower * rhs[j - 1]) / diagonal;
  }
  for (int j = n - 2; j >= 1; --j) velocities[j] = rhs[j] - upper[j] * velocities[j + 1];
  return velocities;
}

// Fritsch-Carlson slopes with Fritsch-Butland's weighted harmonic mean (as PCHIP): 0
// where a coordinate turns round or is flat on either side (any other slope there would
// carry it past the point), else a mean of the two chords' slopes that is at most three
// times the smaller, which keeps each cubic monotone between its two points.
std::vector<kin::PoseVector> monotone(const std::vector<kin::PoseVector>& knots, const std::vector<double>& times) {
  const int n = int(knots.size());
  std::vector<kin::PoseVector> velocities(n, kin::PoseVector::Zero());
  for (int j = 1; j + 1 < n; ++j) {
    const double h0 = times[j] - times[j - 1], h1 = times[j + 1] - times[j];
    const double w0 = 2 * h1 + h0, w1 = h1 + 2 * h0;
    for (int a = 0; a < 6; ++a) {
      const double d0 = (knots[j][a] - knots[j - 1][a]) / h0, d1 = (knots[j + 1][a] - knots[j][a]) / h1;
      if (!(d0 * d1 > 0)) continue;
      const double mean = (w0 + w1) / (w0 / d0 + w1 / d1);
      const double bound = 3 * std::min(std::abs(d0), std::abs(d1));  // holds already; rounding aside
      velocities[j][a] = std::copysign(std::min(std::abs(mean), bound), d0);
    }
  }
  return velocities;
}

// Coordinate a's overshoot on segment j with the velocities at its ends.
double segment_overshoot(const std::vector<kin::PoseVector>& knots, const std::vector<double>& times, int j, int a,
                         double v0, double v1) {
  const double h = times[j + 1] - times[j];
  return hermite_overshoot(knots[j][a], knots[j + 1][a], v0 * h, v1 * h);
}

}  // namespace

CubicExtrema hermite_extrema(double p0, double p1, double m0, double m1) {
  // The cubic's derivative a u^2 + b u + c.
  const double a = 6 * (p0 - p1) + 3 * m0 + 3 * m1, b = -6 * (p0 - p1) - 4 * m0 - 2 * m1, c = m0;
  double roots[2];
  int found = 0;
  if (std::abs(a) < 1e-300) {
    if (b != 0) roots[found++] = -c / b;
  } else {
    const double disc = b * b - 4 * a * c;
    if (disc >= 0) {
      const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
      if (q != 0) roots[found++] = c / q;
      roots[found++] = q / a;
    }
  }
  CubicExtrema out;
  for (int k = 0; k < found; ++k) {
    if (roots[k] > 0 && roots[k] < 1) out.u[out.count++] = roots[k];
  }
  return out;
}

double hermite_overshoot(double p0, double p1, double m0, double m1) {
  const double low = std::min(p0, p1), high = std::max(p0, p1);
  const CubicExtrema e = hermite_extrema(p0, p1, m0, m1);
  double beyond = 0;
  for (int k = 0; k < e.count; ++k) {
    const double u = e.u[k], u2 = u * u, u3 = u2 * u;
    const double p = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1;
    beyond = std::max({beyond, p - high, low - p});
  }
  return beyond;
}

std::vector<kin::PoseVector> knot_velocities(const std::vector<kin::PoseVector>& knots,
                                             const std::vector<double>& times, const kin::PoseVector& overshoot) {
  const std::vector<kin::PoseVector> shape_preserving = monotone(knots, times);
  std::vector<kin::PoseVector> velocities = shape_preserving;
  const int n = int(knots.size());
  if (n < 3 || (overshoot.array() <= 0).all()) return velocities;
  const std::vector<kin::PoseVector> smooth = clamped_spline(knots, times);
  for (int a = 0; a < 6; ++a) {
    if (!(overshoot[a] > 0)) continue;
    // share[j]: how much of the C2 spline's velocity knot j keeps (1 all of it, 0 the
    // monotone one's). A segment's cubic depends on its two ends only, and with both
    // at 0 it stays within its points: so each segment over the tolerance can find, by
    // bisection, a common cap on its two shares under which it is within. Lowering a
    // share can push the neighbouring segment over; a few passes settle it.
    std::vector<double> share(n, 1.0);
    const auto velocity = [&](int j, double s) { return (1 - s) * shape_preserving[j][a] + s * smooth[j][a]; };
    const auto over = [&](int j, double s0, double s1) {
      return segment_overshoot(knots, times, j, a, velocity(j, s0), velocity(j + 1, s1)) > overshoot[a];
    };
    bool within = false;
    for (int pass = 0; pass < kBlendPasses && !within; ++pass) {
      within = true;
      for (int j = 0; j + 1 < n; ++j) {
        if (!over(j, share[j], share[j + 1])) continue;
        within = false;
        double ok = 0, too_much = 1;
        for (int k = 0; k < kBisections; ++k) {
          const double cap = 0.5 * (ok + too_much);
          (over(j, std::min(share[j], cap), std::min(share[j + 1], cap)) ? too_much : ok) = cap;
        }
        share[j] = std::min(share[j], ok);
        share[j + 1] = std::min(share[j + 1], ok);
      }
    }
    for (int j = 0; j + 1 < n && within; ++j) within = !over(j, share[j], share[j + 1]);
    if (!within) continue;  // not settled: this axis keeps the monotone velocities
    for (int j = 1; j + 1 < n; ++j) velocities[j][a] = velocity(j, share[j]);
  }
  return velocities;
}

}  // namespace hexapod::motion::detail
