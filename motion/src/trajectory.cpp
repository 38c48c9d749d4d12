// plan_trajectory: a shape-preserving piecewise cubic in pose space through the points
// (or a C2 spline within an overshoot the caller allows), timed to the legs' limits,
// validated along its length, as leg PVT segments.
#include "hexapod/motion/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <optional>
#include <tuple>

#include "hexapod/kinematics/inverse.hpp"
#include "hexapod/kinematics/workspace.hpp"
#include "hexapod/motion/controller_limits.hpp"
#include "internal.hpp"
#include "knot_velocities.hpp"

namespace hexapod::motion {

using namespace detail;

namespace {

constexpr double kClock = galil::kPvtSamplesPerSecond;  // samples/s
constexpr int kSplineScanSamples = 1024;    // leg samples over the whole motion (limits, strokes)
constexpr int kSplineScanPerSegment = 32;   // and at least this many between two points
constexpr double kLongestTrajectory_s = 3600;  // s: a plan that long has ~30000 PV segments per leg
constexpr double kSamePose = 1e-9;          // mm (and mm of leg): points closer are the same point
constexpr int kTimingRounds = 12;           // scaling rounds with a speed (two or three in practice)

// The piecewise cubic through (times[j], points[j]) in Hermite form: on [t_j, t_j+1]
// the cubic of the two points and their velocities m_j (detail::knot_velocities: zero
// at both ends, shape-preserving within `overshoot` per coordinate).
class PoseSpline {
 public:
  struct State {
    kin::PoseVector position, velocity, acceleration;  // mm, rad; per s; per s^2
  };

  PoseSpline(const std::vector<kin::Pose>& points, std::vector<double> times, const kin::PoseVector& overshoot)
      : times_(std::move(times)) {
    for (const kin::Pose& p : points) knots_.push_back(p.vector());
    velocities_ = knot_velocities(knots_, times_, overshoot);
  }

  double duration() const { return times_.back(); }
  int segments() const { return int(times_.size()) - 1; }
  const std::vector<double>& times() const { return times_; }
  const kin::PoseVector& velocity_at_knot(int j) const { return velocities_[j]; }

  // The segment holding t: the last knot at or before it, at most the last segment.
  int segment_of(double t) const {
    const auto it = std::upper_bound(times_.begin(), times_.end(), t);
    return std::clamp(int(it - times_.begin()) - 1, 0, segments() - 1);
  }

  State at(double t) const { return at(t, segment_of(t)); }
  // On segment j's cubic (at its end point: the acceleration with which it arrives).
  State at(double t, int j) const {
    const double h = times_[j + 1] - times_[j];
    const double u = std::clamp((t - times_[j]) / h, 0.0, 1.0), u2 = u * u, u3 = u2 * u;
    const kin::PoseVector &p0 = knots_[j], &p1 = knots_[j + 1];
    const kin::PoseVector m0 = velocities_[j] * h, m1 = velocities_[j + 1] * h;
    State s;
    s.position = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1;
    s.velocity = ((6 * u2 - 6 * u) * (p0 - p1) + (3 * u2 - 4 * u + 1) * m0 + (3 * u2 - 2 * u) * m1) / h;
    s.acceleration = ((12 * u - 6) * (p0 - p1) + (6 * u - 4) * m0 + (6 * u - 2) * m1) / (h * h);
    return s;
  }
  kin::Pose pose(double t) const { return kin::Pose::from_vector(at(t).position); }

  // Times inside segment j where coordinate `axis` has an extremum (its velocity's roots).
  std::vector<double> extrema(int j, int axis) const {
    const double h = times_[j + 1] - times_[j];
    const CubicExtrema e = hermite_extrema(knots_[j][axis], knots_[j + 1][axis], velocities_[j][axis] * h,
                                           velocities_[j + 1][axis] * h);
    std::vector<double> out;
    for (int k = 0; k < e.count; ++k) out.push_back(times_[j] + e.u[k] * h);
    return out;
  }

 private:
  std::vector<double> times_;                // s from the start, knot j at times_[j]
  std::vector<kin::PoseVector> knots_;       // the points, mm and rad
  std::vector<kin::PoseVector> velocities_;  // at the knots, mm/s and rad/s
};

// The legs of a moving pose: positions from the geometry, their time derivatives from
// the pose's velocity and acceleration. R = Rz(psi) Ry(theta) Rx(phi), so
// R' = Z'YX + ZY'X + ZYX' and R'' = Z''YX + ZY''X + ZYX'' + 2 (Z'Y'X + Z'YX' + ZY'X').
class SplineLegs {
 public:
  struct Motion {
    kin::LegVector position, velocity, acceleration;  // leg deltas, mm; mm/s; mm/s^2
  };

  SplineLegs(const kin::Geometry& g, const kin::Vec3& pivot) : length_at_zero_(g.length_at_zero) {
    for (int i = 0; i < kin::kLegs; ++i) {
      arm_[i] = g.plate_joints[i] - pivot;
      offset_[i] = kin::Vec3(0, 0, g.home_height) + pivot - g.base_joints[i];
    }
  }

  Motion of(const PoseSpline::State& s) const {
    const kin::PoseVector &p = s.position, &v = s.velocity, &a = s.acceleration;
    // Each elementary rotation, its first and second time derivatives.
    struct Turn {
      kin::Mat3 r, r1, r2;
    };
    const auto turn = [](int axis, double angle, double rate, double acceleration) {
      const double c = std::cos(angle), sn = std::sin(angle);
      kin::Mat3 r, d, dd;  // R(q), dR/dq, d2R/dq2
      if (axis == 2) {
        r << c, -sn, 0, sn, c, 0, 0, 0, 1;
        d << -sn, -c, 0, c, -sn, 0, 0, 0, 0;
        dd << -c, sn, 0, -sn, -c, 0, 0, 0, 0;
      } else if (axis == 1) {
        r << c, 0, sn, 0, 1, 0, -sn, 0, c;
        d << -sn, 0, c, 0, 0, 0, -c, 0, -sn;
        dd << -c, 0, -sn, 0, 0, 0, sn, 0, -c;
      } else {
        r << 1, 0, 0, 0, c, -sn, 0, sn, c;
        d << 0, 0, 0, 0, -sn, -c, 0, c, -sn;
        dd << 0, 0, 0, 0, -c, sn, 0, -sn, -c;
      }
      return Turn{r, d * rate, dd * rate * rate + d * acceleration};
    };
    const Turn z = turn(2, p[5], v[5], a[5]), y = turn(1, p[3], v[3], a[3]), x = turn(0, p[4], v[4], a[4]);
    const kin::Mat3 r = z.r * y.r * x.r;
    const kin::Mat3 r1 = z.r1 * y.r * x.r + z.r * y.r1 * x.r + z.r * y.r * x.r1;
    const kin::Mat3 r2 = z.r2 * y.r * x.r + z.r * y.r2 * x.r + z.r * y.r * x.r2 +
                         2 * (z.r1 * y.r1 * x.r + z.r1 * y.r * x.r1 + z.r * y.r1 * x.r1);
    const kin::Vec3 t = p.head<3>(), t1 = v.head<3>(), t2 = a.head<3>();
    Motion out;
    for (int i = 0; i < kin::kLegs; ++i) {
      const kin::Vec3 leg = t + offset_[i] + r * arm_[i];
      const kin::Vec3 d1 = t1 + r1 * arm_[i], d2 = t2 + r2 * arm_[i];
      const double l = leg.norm(), l1 = leg.dot(d1) / l;
      out.position[i] = l - length_at_zero_[i];
      out.velocity[i] = l1;
      out.acceleration[i] = (d1.squaredNorm() + leg.dot(d2) - l1 * l1) / l;
    }
    return out;
  }

 private:
  std::array<kin::Vec3, kin::kLegs> arm_;     // p_i - pivot, platform frame, mm
  std::array<kin::Vec3, kin::kLegs> offset_;  // (0, 0, h) + pivot - b_i, mm
  kin::LegVector length_at_zero_;
};

struct SplinePeak {
  double value = 0;   // the largest |quantity| (units of the quantity)
  double time_s = 0;  // s from the start, where
};

// The legs sampled densely along the spline (every knot among the samples), with the
// largest speeds and accelerations, segment by segment: the acceleration may jump at a
// point, so each segment's end is taken with the acceleration it arrives with.
struct SplineScan {
  std::vector<double> time;                  // s from the start
  std::vector<SplineLegs::Motion> legs;
  std::vector<int> knot_sample;              // index of each knot's sample
  std::array<SplinePeak, kin::kLegs> speed, acceleration;  // mm/s, mm/s^2
  SplinePeak translational_speed;            // mm/s, |d(x, y, z)/dt|

  double speed_ratio(const LegLimits& l, int* leg = nullptr) const { return ratio(speed, l.speed, leg); }
  double acceleration_ratio(const LegLimits& l, int* leg = nullptr) const {
    return ratio(acceleration, l.acceleration, leg);
  }

 private:
  static double ratio(const std::array<SplinePeak, kin::kLegs>& peaks, double limit, int* leg) {
    double worst = 0;
    for (int i = 0; i < kin::kLegs; ++i) {
      if (peaks[i].value / limit > worst) {
        worst = peaks[i].value / limit;
        if (leg) *leg = i;
      }
    }
    return worst;
  }
};

// The largest f over one segment's samples (smooth between its ends), a sampled maximum
// refined by the parabola through three neighbouring samples (the samples need not be
// equally spaced): inside, it and its two neighbours; at an end, the end and the two
// next to it, the maximum kept between the end and the next sample.
SplinePeak refined_peak(const std::vector<double>& f, const std::vector<double>& time) {
  const std::size_t n = f.size();
  SplinePeak best;
  for (std::size_t k = 0; k < n; ++k) {
    double value = f[k], at = time[k];
    const bool local_max = (k == 0 || f[k] >= f[k - 1]) && (k + 1 == n || f[k] >= f[k + 1]);
    if (local_max && n >= 3) {
      // f = f[c] + beta x + alpha x^2 with x = t - time[c], c the middle sample.
      const std::size_t c = std::clamp<std::size_t>(k, 1, n - 2);
      const double a = time[c] - time[c - 1], b = time[c + 1] - time[c];
      const double d0 = f[c - 1] - f[c], d2 = f[c + 1] - f[c];
      const double alpha = (d0 / a + d2 / b) / (a + b), beta = (d2 - alpha * b * b) / b;
      const double lo = time[k == 0 ? 0 : k - 1] - time[c], hi = time[k + 1 == n ? n - 1 : k + 1] - time[c];
      if (alpha < 0) {
        const double x = std::clamp(-beta / (2 * alpha), lo, hi);
        value = std::max(value, f[c] + beta * x + alpha * x * x);
        if (value > f[k]) at = time[c] + x;
      }
    }
    if (value > best.value) best = SplinePeak{value, at};
  }
  return best;
}

SplineScan scan_spline(const PoseSpline& spline, const SplineLegs& legs) {
  SplineScan out;
  const double total = spline.duration();
  const int segments = spline.segments();
  for (int j = 0; j < segments; ++j) {
    const double t0 = spline.times()[j], h = spline.times()[j + 1] - t0;
    const int count = std::max(kSplineScanPerSegment, int(std::ceil(kSplineScanSamples * h / total)));
    out.knot_sample.push_back(int(out.time.size()));
    for (int q = 0; q < count; ++q) out.time.push_back(t0 + h * q / count);
  }
  out.knot_sample.push_back(int(out.time.size()));
  out.time.push_back(total);
  out.legs.reserve(out.time.size());
  std::vector<double> translational(out.time.size());
  for (std::size_t k = 0; k < out.time.size(); ++k) {
    const PoseSpline::State s = spline.at(out.time[k]);
    out.legs.push_back(legs.of(s));
    translational[k] = s.velocity.head<3>().norm();
  }
  // Segment by segment, its samples and its end as it arrives there.
  std::vector<double> t, f;
  for (int j = 0; j < segments; ++j) {
    const int begin = out.knot_sample[j], end = out.knot_sample[j + 1];  // end: the next knot's sample
    const SplineLegs::Motion arrival = j + 1 < segments ? legs.of(spline.at(out.time[end], j)) : out.legs[end];
    t.assign(out.time.begin() + begin, out.time.begin() + end + 1);
    f.assign(translational.begin() + begin, translational.begin() + end + 1);  // continuous at the knots
    if (const SplinePeak p = refined_peak(f, t); p.value > out.translational_speed.value) out.translational_speed = p;
    const auto keep_peak = [&](SplinePeak& best, const auto& value_at) {
      for (int k = begin; k < end; ++k) f[k - begin] = value_at(out.legs[k]);
      f.back() = value_at(arrival);
      if (const SplinePeak p = refined_peak(f, t); p.value > best.value) best = p;
    };
    for (int i = 0; i < kin::kLegs; ++i) {
      keep_peak(out.speed[i], [i](const SplineLegs::Motion& m) { return std::abs(m.velocity[i]); });
      keep_peak(out.acceleration[i], [i](const SplineLegs::Motion& m) { return std::abs(m.acceleration[i]); });
    }
  }
  return out;
}

// The scan's samples from index `begin` to `end` as a path grid in s = t / duration,
// the derivatives with respect to the stretch's own parameter.
PathGrid grid_of(const SplineScan& scan, int begin, int end, double duration) {
  PathGrid grid;
  grid.s0 = scan.time[begin] / duration;
  grid.s1 = scan.time[end] / duration;
  const double span = scan.time[end] - scan.time[begin];  // s per unit of the stretch's parameter
  grid.s.reserve(end - begin + 1);
  grid.legs.reserve(end - begin + 1);
  for (int k = begin; k <= end; ++k) {
    grid.s.push_back(scan.time[k] / duration);
    LegDerivatives d;
    d.position = scan.legs[k].position;
    d.first = scan.legs[k].velocity * span;
    d.second = scan.legs[k].acceleration * span * span;
    d.third = kin::LegVector::Zero();
    grid.legs.push_back(d);
  }
  return grid;
}

// Whole samples of the PVT clock, each at least one after the one before.
std::vector<double> on_pvt_clock(const std::vector<double>& times) {
  std::vector<double> out(times.size());
  double previous = -1;
  for (std::size_t j = 0; j < times.size(); ++j) {
    out[j] = std::max(std::round(times[j] * kClock), previous + 1);
    previous = out[j];
  }
  for (double& t : out) t /= kClock;
  return out;
}

std::string at_time(double t) { return fmt::format("t={:.3f} s", t); }

// Where a time lies, for a text: "point 2 at t=1.000 s" or "between points 2 and 3 at t=1.234 s".
std::string trajectory_location(const PoseSpline& spline, double t) {
  const int j = spline.segment_of(t);
  for (int k : {j, j + 1}) {
    if (std::abs(t - spline.times()[k]) <= 1e-9) return fmt::format("point {} at {}", k, at_time(t));
  }
  return fmt::format("between points {} and {} at {}", j, j + 1, at_time(t));
}

Reason trajectory_request_reason(Problem problem, double value, double limit, std::string unit, std::string text) {
  return request_reason(problem, -1, value, limit, std::move(unit), std::move(text));
}

// What the request holds besides what plan_move checks.
void check_trajectory_request(const std::vector<kin::Pose>& points, const TrajectoryTiming& timing,
                              const PlanRequest& request, std::vector<Reason>& reasons) {
  if (points.size() < 2) {
    reasons.push_back(trajectory_request_reason(Problem::invalid_option, double(points.size()), 2, "",
                                                "a trajectory needs at least two points (the first where the "
                                                "platform is)"));
  }
  for (std::size_t j = 0; j < points.size(); ++j) check_finite(points[j], fmt::format("point {}", j), reasons);
  if (request.mode != ExecutionMode::pvt) {
    reasons.push_back(trajectory_request_reason(Problem::invalid_option, 0, 0, "",
                                                "a trajectory runs as leg PVT only: the request's mode must be pvt"));
  }
  if (request.profile != ProfileKind::trapezoid) {
    reasons.push_back(trajectory_request_reason(
        Problem::invalid_option, 0, 0, "",
        "a trajectory limits leg speed and acceleration, not jerk: the request's profile must be trapezoid"));
  }
  if (request.max_path_speed) {
    reasons.push_back(trajectory_request_reason(Problem::invalid_option, *request.max_path_speed, 0, "1/s",
                                                "max_path_speed is for straight moves: a trajectory's timing is "
                                                "its speed or its times"));
  }
  const bool by_speed = timing.speed_mm_s.has_value(), by_times = !timing.times_s.empty();
  if (by_speed == by_times) {
    reasons.push_back(trajectory_request_reason(Problem::invalid_option, 0, 0, "",
                                                "a trajectory needs either a speed or the times of its points"));
    return;
  }
  if (by_speed) {
    const double v = *timing.speed_mm_s;
    if (!std::isfinite(v) || !(v > 0)) {
      reasons.push_back(trajectory_request_reason(
          std::isfinite(v) ? Problem::invalid_limit : Problem::not_finite, v, 0, "mm/s",
          fmt::format("the trajectory's speed {} mm/s must be a finite number above 0", number(v))));
    }
    return;
  }
  const std::vector<double>& times = timing.times_s;
  if (times.size() != points.size()) {
    reasons.push_back(trajectory_request_reason(
        Problem::invalid_option, double(times.size()), double(points.size()), "",
        fmt::format("{} times for {} points: one time per point", times.size(), points.size())));
    return;
  }
  if (times.front() != 0) {
    reasons.push_back(trajectory_request_reason(
        Problem::invalid_option, times.front(), 0, "s",
        fmt::format("time 0 is {} s: the first point is where the motion starts, at 0 s", number(times.front()))));
  }
  for (std::size_t j = 0; j < times.size(); ++j) {
    if (!std::isfinite(times[j])) {
      reasons.push_back(trajectory_request_reason(Problem::not_finite, times[j], 0, "s",
                                                  fmt::format("time {} is not a finite number", j)));
    } else if (j > 0 && std::round(times[j] * kClock) <= std::round(times[j - 1] * kClock)) {
      reasons.push_back(trajectory_request_reason(
          Problem::invalid_option, times[j], times[j - 1], "s",
          fmt::format("time {} ({} s) is not a PVT sample (1/{} s) after time {} ({} s)", j, number(times[j]),
                      kClock, j - 1, number(times[j - 1]))));
    }
  }
  if (std::isfinite(times.back()) && times.back() > kLongestTrajectory_s) {
    reasons.push_back(trajectory_request_reason(
        Problem::invalid_option, times.back(), kLongestTrajectory_s, "s",
        fmt::format("the trajectory would last {} s, more than a plan may ({} s)", number(times.back()),
                    kLongestTrajectory_s)));
  }
}

// The overshoot allowed: 0 or more in each unit, infinity meaning the C2 spline.
void check_shape(const TrajectoryShape& shape, std::vector<Reason>& reasons) {
  for (const auto& [value, unit] : {std::pair{shape.overshoot_mm, "mm"}, std::pair{shape.overshoot_rad, "rad"}}) {
    if (value >= 0) continue;  // NaN and negative values are not
    reasons.push_back(trajectory_request_reason(
        std::isnan(value) ? Problem::not_finite : Problem::invalid_option, value, 0, unit,
        fmt::format("the trajectory's overshoot tolerance {} {} must be 0 (never past the points) or more",
                    number(value), unit)));
  }
}

// Every point as a pose, each reason with its point.
void check_points(const config::HexapodConfig& config, const std::vector<kin::Pose>& points, const kin::Vec3& pivot,
                  std::vector<Reason>& reasons) {
  const int last = int(points.size()) - 1;
  for (int j = 0; j <= last; ++j) {
    const kin::PoseCheck c = kin::check_pose(config.geometry, config.workspace, points[j], pivot);
    const Where where = j == 0 ? Where::start : j == last ? Where::end : Where::point;
    for (const auto& kr : c.reasons) {
      Reason r = located(kr, where, double(j) / last, fmt::format("point {}", j));
      r.point = j;
      reasons.push_back(std::move(r));
    }
  }
}

// Between every two points: a few full workspace checks, each coordinate at its
// extrema (a spline can overshoot a point), the legs' strokes along the samples.
void check_between_points(const config::HexapodConfig& config, const PoseSpline& spline, const SplineScan& scan,
                          const kin::Vec3& pivot, std::vector<Reason>& reasons) {
  const double total = spline.duration();
  const auto pose_at = [&](double s) { return spline.pose(s * total); };
  const LocationText location = [&](double s) { return trajectory_location(spline, s * total); };
  for (int j = 0; j < spline.segments(); ++j) {
    WorstReasons worst;
    const double s0 = spline.times()[j] / total, s1 = spline.times()[j + 1] / total;
    check_interior_poses(config, pivot, pose_at, s0, s1, kInteriorPoseChecks, location, worst);
    for (int axis = 0; axis < 6; ++axis) {
      for (double t : spline.extrema(j, axis)) {
        const kin::PoseCheck c = kin::check_pose(config.geometry, config.workspace, spline.pose(t), pivot);
        for (const auto& kr : c.reasons) {
          if (kr.violation != kin::Violation::axis_range || kr.index != axis) continue;
          worst.keep(located(kr, Where::path, t / total, location(t / total)), std::abs(kr.value - kr.limit));
        }
      }
    }
    check_strokes(config.geometry, grid_of(scan, scan.knot_sample[j], scan.knot_sample[j + 1], total),
                  [&](double s) { return kin::leg_deltas(config.geometry, pose_at(s), pivot); }, location, worst);
    std::vector<Reason> found;
    worst.append_to(found);
    for (Reason& r : found) {
      r.point = j;
      r.time_s = r.s * total;
      reasons.push_back(std::move(r));
    }
  }
}

// The legs' limits against what the spline needs, one reason per leg and quantity.
void check_leg_limits(const PoseSpline& spline, const SplineScan& scan, const LegLimits& limits,
                      std::vector<Reason>& reasons) {
  const double needed = std::max(scan.speed_ratio(limits), std::sqrt(scan.acceleration_ratio(limits)));
  for (int i = 0; i < kin::kLegs; ++i) {
    for (const auto& [peak, limit, quantity, unit] :
         {std::tuple{scan.speed[i], limits.speed, "speed", "mm/s"},
          std::tuple{scan.acceleration[i], limits.acceleration, "acceleration", "mm/s^2"}}) {
      if (peak.value <= limit) continue;
      Reason r{Problem::leg_limit, Where::path, peak.time_s / spline.duration(), i, peak.value, limit, unit,
               fmt::format("{}: leg {} {} {} {} is above the limit {} {} (the times {} times as long would do)",
                           trajectory_location(spline, peak.time_s), i + 1, quantity, number(peak.value), unit,
                           number(limit), unit, number(std::ceil(needed * 1000) / 1000))};
      r.point = spline.segment_of(peak.time_s);
      r.time_s = peak.time_s;
      reasons.push_back(std::move(r));
    }
  }
}

struct TimedSpline {
  PoseSpline spline;
  SplineScan scan;  // of that spline
};

// With a speed: each segment as long as its translation at the speed or its largest
// leg change at the leg speed, then the whole scaled until the fastest of the
// translational speed, the leg speeds and accelerations is at its limit; on the PVT
// clock, rescaled until that holds too.
std::optional<TimedSpline> time_by_speed(const std::vector<kin::Pose>& points, const std::vector<kin::LegVector>& legs,
                                        double speed, const LegLimits& limits, const SplineLegs& spline_legs,
                                        const kin::PoseVector& overshoot, std::vector<Reason>& reasons) {
  std::vector<double> times{0};
  for (std::size_t j = 1; j < points.size(); ++j) {
    const double chord = (points[j].vector() - points[j - 1].vector()).head<3>().norm();
    const double leg_change = (legs[j] - legs[j - 1]).cwiseAbs().maxCoeff();
    if (chord <= kSamePose && leg_change <= kSamePose) {
      Reason r = trajectory_request_reason(
          Problem::invalid_option, chord, kSamePose, "mm",
          fmt::format("points {} and {} are the same pose: at a speed no time passes between them", j - 1, j));
      r.where = Where::point;
      r.point = int(j - 1);
      reasons.push_back(std::move(r));
    }
    times.push_back(times.back() + std::max(chord / speed, leg_change / limits.speed));
  }
  if (!reasons.empty()) return std::nullopt;
  const LegLimits planned = with_margin(limits);
  for (int round = 0; round < kTimingRounds; ++round) {
    if (round > 0) times = on_pvt_clock(times);
    TimedSpline timed{PoseSpline(points, times, overshoot), {}};
    timed.scan = scan_spline(timed.spline, spline_legs);
    const SplineScan& scan = timed.scan;
    const double excess = std::max({scan.translational_speed.value / speed, scan.speed_ratio(planned),
                                    std::sqrt(scan.acceleration_ratio(planned))});
    if (round > 0 && excess <= 1) return timed;
    // The first round scales the free shape exactly; later ones only undo what the clock
    // rounding added, with a little more each time so that they end.
    const double factor = round == 0 ? excess : std::max(excess, 1.0) * (1 + 1e-4 * std::ldexp(1.0, round));
    for (double& t : times) t *= factor;
    if (times.back() > kLongestTrajectory_s) {
      reasons.push_back(trajectory_request_reason(
          Problem::invalid_option, times.back(), kLongestTrajectory_s, "s",
          fmt::format("at {} mm/s the trajectory would last {} s, more than a plan may ({} s)", number(speed),
                      number(times.back()), kLongestTrajectory_s)));
      return std::nullopt;
    }
  }
  reasons.push_back(trajectory_request_reason(Problem::tolerance_not_met, 0, 0, "",
                                              "no timing on the PVT clock keeps the legs within their limits"));
  return std::nullopt;
}

}  // namespace

PlanResult plan_trajectory(const config::HexapodConfig& config, const std::vector<kin::Pose>& points,
                           const TrajectoryTiming& timing, const PlanRequest& request,
                           const TrajectoryShape& shape) {
  PlanResult result;
  check_trajectory_request(points, timing, request, result.reasons);
  check_shape(shape, result.reasons);
  const ResolvedRequest resolved = resolve_request(config, request, result.reasons);
  if (refused(result, PlanStatus::invalid_request)) return result;
  const kin::Geometry& g = config.geometry;
  const LegLimits& limits = resolved.limits;
  const kin::Vec3& pivot = resolved.pivot;
  check_points(config, points, pivot, result.reasons);
  if (refused(result, PlanStatus::unreachable)) return result;

  std::vector<kin::LegVector> point_legs;
  for (const kin::Pose& p : points) point_legs.push_back(kin::leg_deltas(g, p, pivot));
  const SplineLegs spline_legs(g, pivot);
  kin::PoseVector overshoot;
  overshoot << shape.overshoot_mm, shape.overshoot_mm, shape.overshoot_mm, shape.overshoot_rad, shape.overshoot_rad,
      shape.overshoot_rad;
  std::optional<TimedSpline> timed;
  if (timing.speed_mm_s) {
    timed = time_by_speed(points, point_legs, *timing.speed_mm_s, limits, spline_legs, overshoot, result.reasons);
    if (!timed && refused(result, PlanStatus::invalid_request)) return result;
  } else {
    PoseSpline given(points, on_pvt_clock(timing.times_s), overshoot);
    SplineScan scan = scan_spline(given, spline_legs);
    timed = TimedSpline{std::move(given), std::move(scan)};
  }
  const PoseSpline& spline = timed->spline;
  const SplineScan& scan = timed->scan;
  const double total = spline.duration();

  check_between_points(config, spline, scan, pivot, result.reasons);
  if (refused(result, PlanStatus::unreachable)) return result;
  check_leg_limits(spline, scan, limits, result.reasons);
  if (refused(result, PlanStatus::invalid_request)) return result;

  MovePlan& plan = result.plan;
  begin_plan(plan, config, resolved, points.front(), points.back(), ExecutionMode::pvt, ProfileKind::trapezoid);

  // Nothing moving faster than a leg at its limits: every leg's travel through the
  // points at its top speed, and its net change rest to rest.
  for (int i = 0; i < kin::kLegs; ++i) {
    double travel = 0;
    for (std::size_t j = 1; j < points.size(); ++j) travel += std::abs(point_legs[j][i] - point_legs[j - 1][i]);
    const double net = std::abs(point_legs.back()[i] - point_legs.front()[i]);
    plan.lower_bound_s = std::max({plan.lower_bound_s, travel / limits.speed,
                                   rest_to_rest_time(ProfileKind::trapezoid, net, limits.speed, limits.acceleration,
                                                     limits.jerk)});
  }

  const LegSteps motor_start = motor_start_of(request, point_legs.front(), plan.steps_per_mm);
  leg_directions(grid_of(scan, 0, int(scan.time.size()) - 1, total), request.backlash, plan);
  plan_take_up(config, limits, request.backlash, plan);
  const LegSteps motor_base = motor_base_of(plan, motor_start, point_legs.front());
  fill_leg_motion(plan, point_legs.front(), point_legs.back(), motor_start, motor_base);

  std::vector<int> breakpoints;
  for (double t : spline.times()) breakpoints.push_back(int(std::lround(t * kClock)));
  PvtSource source;
  source.pose = [&](double t) { return spline.pose(t); };
  source.legs = [&](double t) { return kin::leg_deltas(g, spline.pose(t), pivot); };
  source.knot = [&](double t, kin::LegVector& position, kin::LegVector& velocity) {
    const SplineLegs::Motion m = spline_legs.of(spline.at(t));
    position = m.position;
    velocity = m.velocity;
  };
  const PvtBuildResult pvt = build_pvt_segments(g, pivot, breakpoints, source, request.tolerance, motor_base, plan);
  if (!take_pvt_result(pvt, leg_error_gain(g, points, pivot), result)) return result;
  plan.predicted_deviation = predicted_deviation(plan);

  for (int j = 0; j <= spline.segments(); ++j) {
    plan.via.push_back(ViaPoint{.time_s = plan.pvt.start_time_s + spline.times()[j],
                                .pose = points[j],
                                .velocity = spline.velocity_at_knot(j)});
  }
  int speed_leg = 0, acceleration_leg = 0;
  const double speed_ratio = scan.speed_ratio(limits, &speed_leg);
  const double acceleration_ratio = std::sqrt(scan.acceleration_ratio(limits, &acceleration_leg));
  const double path_ratio = timing.speed_mm_s ? scan.translational_speed.value / *timing.speed_mm_s : 0;
  if (path_ratio > std::max(speed_ratio, acceleration_ratio)) {
    plan.limiting_leg = -1;
    plan.limiting_quantity = "translational speed";
  } else {
    const bool by_speed = speed_ratio >= acceleration_ratio;
    plan.limiting_leg = by_speed ? speed_leg : acceleration_leg;
    plan.limiting_quantity = by_speed ? "speed" : "acceleration";
  }
  for (int i = 0; i < kin::kLegs; ++i) {
    plan.legs[i].max_speed = scan.speed[i].value;
    plan.legs[i].max_acceleration = scan.acceleration[i].value;
  }
  result.status = PlanStatus::ok;
  return result;
}

}  // namespace hexapod::motion
