#include "hexapod/motion/planner.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include <limits>
#include <map>

#include "hexapod/kinematics/jacobian.hpp"
#include "hexapod/kinematics/workspace.hpp"
#include "hexapod/motion/controller_limits.hpp"
#include "internal.hpp"

namespace hexapod::motion {

using namespace detail;

std::string_view to_string(PlanStatus status) {
  switch (status) {
    case PlanStatus::ok: return "ok";
    case PlanStatus::invalid_request: return "invalid_request";
    case PlanStatus::unreachable: return "unreachable";
    case PlanStatus::tolerance_unreachable: return "tolerance_unreachable";
  }
  return "unknown";
}

std::string_view to_string(Problem problem) {
  switch (problem) {
    case Problem::not_finite: return "not_finite";
    case Problem::invalid_limit: return "invalid_limit";
    case Problem::limit_above_config: return "limit_above_config";
    case Problem::invalid_option: return "invalid_option";
    case Problem::axis_range: return "axis_range";
    case Problem::leg_stroke: return "leg_stroke";
    case Problem::joint_angle: return "joint_angle";
    case Problem::singularity: return "singularity";
    case Problem::tolerance_not_met: return "tolerance_not_met";
  }
  return "unknown";
}

std::string_view to_string(Where where) {
  switch (where) {
    case Where::request: return "request";
    case Where::start: return "start";
    case Where::end: return "end";
    case Where::path: return "path";
  }
  return "unknown";
}

namespace {

constexpr int kGridIntervals = 256;          // path samples for scaling and the segment estimate
constexpr int kInteriorPoseChecks = 8;       // full workspace checks between start and end
constexpr int kVerifyPointsPerSegment = 3;   // forward-kinematics checks per table segment
constexpr double kMinTranslationTolerance = 1e-9;  // mm: below this double precision cannot verify
constexpr double kMinRotationTolerance = 1e-12;    // rad
constexpr double kMotionDeadBand = 1e-9;     // mm: leg changes below this are rounding noise

std::string number(double v) { return fmt::format("{:.6g}", v); }

Reason request_reason(Problem problem, int index, double value, double limit, std::string unit, std::string text) {
  return Reason{problem, Where::request, 0, index, value, limit, std::move(unit), std::move(text)};
}

struct Resolved {
  LegLimits limits;
  kin::Vec3 pivot;
};

void check_limit(std::vector<Reason>& reasons, const char* name, const std::optional<double>& requested,
                 double configured, const char* unit, double& out) {
  out = configured;
  if (!requested) return;
  const double v = *requested;
  if (!std::isfinite(v)) {
    reasons.push_back(request_reason(Problem::not_finite, -1, v, configured, unit,
                                     fmt::format("{} is not a finite number", name)));
  } else if (v <= 0) {
    reasons.push_back(request_reason(Problem::invalid_limit, -1, v, 0, unit,
                                     fmt::format("{} {} {} must be above 0", name, number(v), unit)));
  } else if (v > configured * (1 + 1e-12)) {
    reasons.push_back(request_reason(
        Problem::limit_above_config, -1, v, configured, unit,
        fmt::format("{} {} {} is above the configured {} {}", name, number(v), unit, number(configured), unit)));
  } else {
    out = v;
  }
}

Resolved resolve_request(const config::HexapodConfig& config, const kin::Pose& from, const kin::Pose& to,
                         const PlanRequest& request, std::vector<Reason>& reasons) {
  Resolved r;
  for (const auto& [pose, label] : {std::pair{&from, "from"}, std::pair{&to, "to"}}) {
    const kin::PoseVector v = pose->vector();
    for (int a = 0; a < 6; ++a) {
      if (!std::isfinite(v[a])) {
        reasons.push_back(request_reason(Problem::not_finite, a, v[a], 0, kin::is_angular(a) ? "deg" : "mm",
                                         fmt::format("{} {} is not a finite number", label, kin::kAxisNames[a])));
      }
    }
  }
  r.pivot = request.pivot.value_or(config.pivot);
  if (!r.pivot.allFinite()) {
    reasons.push_back(request_reason(Problem::not_finite, -1, 0, 0, "mm", "pivot is not finite"));
  }
  check_limit(reasons, "max_leg_speed", request.max_leg_speed, config.legs.max_speed, "mm/s", r.limits.speed);
  check_limit(reasons, "max_leg_acceleration", request.max_leg_acceleration, config.legs.max_acceleration,
              "mm/s^2", r.limits.acceleration);
  check_limit(reasons, "max_leg_jerk", request.max_leg_jerk, config.legs.max_jerk, "mm/s^3", r.limits.jerk);
  if (request.profile == ProfileKind::s_curve && !(r.limits.jerk > 0)) {
    reasons.push_back(request_reason(Problem::invalid_limit, -1, r.limits.jerk, 0, "mm/s^3",
                                     "an S-curve needs a jerk limit above 0 (legs.max_jerk_mm_s3)"));
  }
  const auto tolerance_check = [&](double v, double minimum, const char* name, const char* unit) {
    if (!std::isfinite(v) || v < minimum) {
      reasons.push_back(request_reason(
          std::isfinite(v) ? Problem::invalid_option : Problem::not_finite, -1, v, minimum, unit,
          fmt::format("tolerance {} {} {} is below {} {}, what double precision can verify", name, number(v), unit,
                      number(minimum), unit)));
    }
  };
  tolerance_check(request.tolerance.translation_mm, kMinTranslationTolerance, "translation", "mm");
  tolerance_check(request.tolerance.rotation_rad, kMinRotationTolerance, "rotation", "rad");
  if (request.max_segments < 1 || request.max_segments > galil::kMaxCamSegments) {
    reasons.push_back(request_reason(Problem::invalid_option, -1, request.max_segments, galil::kMaxCamSegments, "",
                                     fmt::format("max_segments {} must be in 1..{}", request.max_segments,
                                                 galil::kMaxCamSegments)));
  }
  if (request.min_segments < 1 || request.min_segments > request.max_segments) {
    reasons.push_back(request_reason(Problem::invalid_option, -1, request.min_segments, request.max_segments, "",
                                     fmt::format("min_segments {} must be in 1..max_segments ({})",
                                                 request.min_segments, request.max_segments)));
  }
  if (request.max_cam_moves < 1 || request.max_cam_moves > 64) {
    reasons.push_back(request_reason(Problem::invalid_option, -1, request.max_cam_moves, 64, "",
                                     fmt::format("max_cam_moves {} must be in 1..64", request.max_cam_moves)));
  }
  for (int i = 0; i < kin::kLegs; ++i) {
    if (!std::isfinite(config.legs.backlash[i]) || config.legs.backlash[i] < 0) {
      reasons.push_back(request_reason(Problem::invalid_option, i, config.legs.backlash[i], 0, "mm",
                                       fmt::format("leg {} backlash is not a length >= 0", i + 1)));
    }
    const int d = request.backlash.last_direction[i];
    if (d < -1 || d > 1) {
      reasons.push_back(request_reason(Problem::invalid_option, i, d, 1, "",
                                       fmt::format("leg {} last direction {} must be -1, 0 or +1", i + 1, d)));
    }
  }
  if (!(config.legs.motor_steps_per_mm > 0) || !(config.legs.encoder_counts_per_mm > 0)) {
    reasons.push_back(request_reason(Problem::invalid_option, -1, 0, 0, "",
                                     "the configuration needs steps and counts per mm above 0"));
  }
  return r;
}

Problem problem_of(kin::Violation v) {
  switch (v) {
    case kin::Violation::not_finite: return Problem::not_finite;
    case kin::Violation::axis_range: return Problem::axis_range;
    case kin::Violation::leg_stroke: return Problem::leg_stroke;
    case kin::Violation::joint_angle: return Problem::joint_angle;
    case kin::Violation::singularity: return Problem::singularity;
  }
  return Problem::not_finite;
}

std::string where_text(Where where, double s) {
  if (where == Where::path) return fmt::format("path at s={:.4f}", s);
  return std::string(to_string(where));
}

Reason from_kin(const kin::Reason& k, Where where, double s) {
  return Reason{problem_of(k.violation), where, s, k.index, k.value, k.limit, k.unit,
                where_text(where, s) + ": " + k.text};
}

// Start, end, a few full checks between them, and the legs' strokes along the whole
// line (between samples too: a leg that turns round is followed to its extremum).
void check_workspace(const config::HexapodConfig& config, const StraightLinePath& path, const PathGrid& grid,
                     std::vector<Reason>& reasons) {
  const kin::Geometry& g = config.geometry;
  const kin::PoseCheck start = kin::check_pose(g, config.workspace, path.from(), path.pivot());
  for (const auto& r : start.reasons) reasons.push_back(from_kin(r, Where::start, 0));
  const kin::PoseCheck end = kin::check_pose(g, config.workspace, path.to(), path.pivot());
  for (const auto& r : end.reasons) reasons.push_back(from_kin(r, Where::end, 1));

  // Worst interior violation per (problem, index), by how far it goes past its limit.
  std::map<std::pair<int, int>, std::pair<double, Reason>> worst;
  const auto keep = [&](Reason r, double excess) {
    const auto key = std::pair{int(r.problem), r.index};
    auto it = worst.find(key);
    if (it == worst.end() || excess > it->second.first) worst[key] = {excess, std::move(r)};
  };
  for (int k = 1; k <= kInteriorPoseChecks; ++k) {
    const double s = double(k) / (kInteriorPoseChecks + 1);
    const kin::PoseCheck c = kin::check_pose(g, config.workspace, path.pose(s), path.pivot());
    for (const auto& kr : c.reasons) {
      // Strokes are followed exactly below; axis ranges hold on a line between two points inside them.
      if (kr.violation == kin::Violation::leg_stroke || kr.violation == kin::Violation::axis_range) continue;
      keep(from_kin(kr, Where::path, s), std::abs(kr.value - kr.limit));
    }
  }
  for (int i = 0; i < kin::kLegs; ++i) {
    double lo = grid.legs[0].position[i], hi = lo, s_lo = 0, s_hi = 0;
    const auto consider = [&](double s, double value) {
      if (value > hi) hi = value, s_hi = s;
      if (value < lo) lo = value, s_lo = s;
    };
    for (int k = 1; k <= grid.intervals(); ++k) {
      consider(grid.s[k], grid.legs[k].position[i]);
      const double d0 = grid.legs[k - 1].first[i], d1 = grid.legs[k].first[i];
      if (d0 * d1 < 0 && grid.legs[k - 1].second[i] != 0) {
        // The leg turns round between two samples: one Newton step finds its extremum.
        const double ds = (grid.s1 - grid.s0);
        const double s = std::clamp(grid.s[k - 1] - ds * d0 / grid.legs[k - 1].second[i], grid.s[k - 1], grid.s[k]);
        consider(s, path.leg_positions(s)[i]);
      }
    }
    const double at_start = grid.legs.front().position[i], at_end = grid.legs.back().position[i];
    if (hi > g.stroke_max[i] && hi > std::max(at_start, at_end)) {
      keep(Reason{Problem::leg_stroke, Where::path, s_hi, i, hi, g.stroke_max[i], "mm",
                  fmt::format("{}: leg {} length change {} mm is above the stroke maximum {} mm",
                              where_text(Where::path, s_hi), i + 1, number(hi), number(g.stroke_max[i]))},
           hi - g.stroke_max[i]);
    }
    if (lo < g.stroke_min[i] && lo < std::min(at_start, at_end)) {
      keep(Reason{Problem::leg_stroke, Where::path, s_lo, i, lo, g.stroke_min[i], "mm",
                  fmt::format("{}: leg {} length change {} mm is below the stroke minimum {} mm",
                              where_text(Where::path, s_lo), i + 1, number(lo), number(g.stroke_min[i]))},
           g.stroke_min[i] - lo);
    }
  }
  for (auto& [key, entry] : worst) reasons.push_back(std::move(entry.second));
}


// Leading-order interpolation error: between table points h apart, linear
// interpolation misses leg i by (h^2/8) l_i'' at most (at the middle of a segment, all
// legs at once), which moves the platform by (h^2/8) J^-1 l''. Returns the largest
// |J^-1 l''| over translations and over rotations, per unit s^2, padded for its
// variation between samples.
struct CurvatureEffect {
  double translation = 0;  // mm
  double rotation = 0;     // rad
};

CurvatureEffect curvature_effect(const kin::Geometry& g, const StraightLinePath& path, const PathGrid& grid) {
  CurvatureEffect out;
  double step_t = 0, step_r = 0;
  kin::PoseVector previous = kin::PoseVector::Zero();
  // The Jacobian changes far more slowly along the path than l'' does: factor it every
  // few samples and use the nearest.
  constexpr int kJacobianEvery = 8;
  Eigen::PartialPivLU<kin::Jacobian> lu;
  for (int k = 0; k <= grid.intervals(); ++k) {
    if (k % kJacobianEvery == 0) {
      const int centre = std::min(k + kJacobianEvery / 2, grid.intervals());
      lu.compute(kin::jacobian(g, path.pose(grid.s[centre]), path.pivot()));
    }
    const kin::PoseVector e = lu.solve(grid.legs[k].second);
    out.translation = std::max(out.translation, e.head<3>().cwiseAbs().maxCoeff());
    out.rotation = std::max(out.rotation, e.tail<3>().cwiseAbs().maxCoeff());
    if (k > 0) {
      step_t = std::max(step_t, (e - previous).head<3>().cwiseAbs().maxCoeff());
      step_r = std::max(step_r, (e - previous).tail<3>().cwiseAbs().maxCoeff());
    }
    previous = e;
  }
  out.translation += 0.5 * step_t;
  out.rotation += 0.5 * step_r;
  // The grid's derivatives are per unit sigma of its stretch; express per unit s.
  const double w = grid.s1 - grid.s0;
  out.translation /= w * w;
  out.rotation /= w * w;
  return out;
}

// Segments per unit s needed for the tolerance (leading order, with a margin for
// the next order).
double segments_per_unit_s(const CurvatureEffect& c, const Tolerance& tol) {
  const double margin = 1.1;
  return std::max(std::sqrt(margin * c.translation / (8 * tol.translation_mm)),
                  std::sqrt(margin * c.rotation / (8 * tol.rotation_rad)));
}

// Largest row sum of |J^-1| over a few poses: pose error per mm of leg error (all legs at once).
PoseDeviation leg_error_gain(const kin::Geometry& g, const StraightLinePath& path) {
  PoseDeviation out;
  for (double s : {0.0, 0.5, 1.0}) {
    const kin::Jacobian j = kin::jacobian(g, path.pose(s), path.pivot());
    const Eigen::Matrix<double, 6, 6> inverse = Eigen::PartialPivLU<kin::Jacobian>(j).inverse();
    const auto sums = inverse.cwiseAbs().rowwise().sum();
    out.translation_mm = std::max(out.translation_mm, sums.head<3>().maxCoeff());
    out.rotation_rad = std::max(out.rotation_rad, sums.tail<3>().maxCoeff());
  }
  return out;
}

// Directions of travel: at the start, at the end, and where each leg turns round.
void leg_directions(const PathGrid& grid, const BacklashState& backlash, MovePlan& plan) {
  for (int i = 0; i < kin::kLegs; ++i) {
    LegMotion& leg = plan.legs[i];
    const double start = grid.legs[0].position[i];
    double excursion = 0;
    for (const auto& d : grid.legs) excursion = std::max(excursion, std::abs(d.position[i] - start));
    if (excursion <= kMotionDeadBand) {
      leg.start_direction = 0;
      plan.end_directions[i] = backlash.last_direction[i];
      leg.end_direction = plan.end_directions[i];
      continue;
    }
    int current = 0;
    for (int k = 0; k <= grid.intervals(); ++k) {
      const int slope = sign_of(grid.legs[k].first[i], 1e-12);
      if (slope == 0) continue;
      if (current == 0) {
        current = slope;
        continue;
      }
      if (slope != current) {
        // Turns round between samples k-1 and k: locate it by the slope's zero.
        const double d0 = grid.legs[k - 1].first[i], d1 = grid.legs[k].first[i];
        const double u = d0 != d1 ? d0 / (d0 - d1) : 0.5;
        leg.reversals_s.push_back(grid.s[k - 1] + std::clamp(u, 0.0, 1.0) * (grid.s[k] - grid.s[k - 1]));
        current = slope;
      }
    }
    // The first motion decides the start direction even when the slope starts at zero.
    int first = 0;
    for (const auto& d : grid.legs) {
      first = sign_of(d.position[i] - start, kMotionDeadBand);
      if (first != 0) break;
    }
    const int initial_slope = sign_of(grid.legs[0].first[i], 1e-12);
    leg.start_direction = initial_slope != 0 ? initial_slope : first;
    leg.end_direction = current != 0 ? current : leg.start_direction;
    plan.end_directions[i] = leg.end_direction;
  }
}

// Galil's SP and AC rounded down to what the controller takes.
std::int64_t floor_to(double value, std::int64_t resolution, std::int64_t minimum, std::int64_t maximum) {
  if (!(value > 0)) return minimum;
  const double steps = std::floor(value / double(resolution));
  const double clamped = std::clamp(steps * double(resolution), double(minimum), double(maximum));
  return std::int64_t(clamped);
}

void plan_take_up(const config::HexapodConfig& config, const LegLimits& limits, const BacklashState& backlash,
                  MovePlan& plan) {
  TakeUp& t = plan.take_up;
  const double spm = plan.steps_per_mm;
  t.speed_steps_s = floor_to(limits.speed * spm, galil::kSpeedResolution, galil::kSpeedResolution, galil::kMaxSpeed);
  t.acceleration_steps_s2 = floor_to(limits.acceleration * spm, galil::kAccelerationResolution,
                                     galil::kAccelerationResolution, galil::kMaxAcceleration);
  for (int i = 0; i < kin::kLegs; ++i) {
    const int last = backlash.last_direction[i];
    const int next = plan.legs[i].start_direction;
    t.steps[i] = 0;
    if (backlash.band_position && std::isfinite((*backlash.band_position)[i]) && next != 0) {
      const double band = std::clamp((*backlash.band_position)[i], 0.0, config.legs.backlash[i]);
      t.steps[i] = round_to_int((next > 0 ? config.legs.backlash[i] - band : -band) * spm);
    } else if (last != 0 && next != 0 && last != next) {
      t.steps[i] = next * round_to_int(config.legs.backlash[i] * spm);
    }
    t.profiles[i] = trapezoid_profile(double(std::abs(t.steps[i])), double(t.speed_steps_s),
                                      double(t.acceleration_steps_s2));
    t.duration_s = std::max(t.duration_s, t.profiles[i].duration());
  }
}

// The master of one cam move: EP as fine as the controller's ranges allow, the
// Galil integers rounded down, and the profile those integers produce.
MasterProfile make_master(ProfileKind kind, const SigmaLimits& sl, int segments, std::int64_t& interval) {
  double ep = double(galil::kMaxCamInterval);
  ep = std::min(ep, std::floor(double(galil::kMaxSpeed) / (sl.velocity * segments)));
  ep = std::min(ep, std::floor(double(galil::kMaxAcceleration) /
                               (std::max(sl.acceleration, sl.deceleration) * segments)));
  interval = std::max<std::int64_t>(1, std::int64_t(std::isfinite(ep) ? std::max(ep, 1.0) : 1.0));
  MasterProfile m;
  m.kind = kind;
  m.distance_counts = interval * segments;
  const double counts = double(m.distance_counts);
  m.speed = floor_to(sl.velocity * counts, galil::kSpeedResolution, galil::kSpeedResolution, galil::kMaxSpeed);
  m.acceleration = floor_to(sl.acceleration * counts, galil::kAccelerationResolution,
                            galil::kAccelerationResolution, galil::kMaxAcceleration);
  if (kind == ProfileKind::s_curve) {
    m.deceleration = m.acceleration;
    m.jerk = std::max<std::int64_t>(1, std::int64_t(std::floor(std::min(sl.jerk * counts, 9e18))));
    m.profile = s_curve_profile(counts, double(m.speed), double(m.acceleration), double(m.jerk));
  } else {
    m.deceleration = floor_to(sl.deceleration * counts, galil::kAccelerationResolution,
                              galil::kAccelerationResolution, galil::kMaxAcceleration);
    m.profile = trapezoid_profile(counts, double(m.speed), double(m.acceleration), double(m.deceleration));
  }
  return m;
}

struct TableCheck {
  PoseDeviation interpolation;  // exact table, linearly interpolated, against exact inverse kinematics
  PoseDeviation rounding;       // whole steps against the exact table, at the table points
  double leg_error_mm = 0;      // largest |interpolated - exact| leg
  double rounding_steps = 0;    // largest |whole - exact| motor step
};

void take_max(PoseDeviation& into, const PoseDeviation& e) {
  into.translation_mm = std::max(into.translation_mm, e.translation_mm);
  into.rotation_rad = std::max(into.rotation_rad, e.rotation_rad);
}

// Builds the cam table of one stretch and checks it at points within every segment:
// the pose the interpolated legs give is one Newton step of forward kinematics from
// the exact pose (the step converges to 1e-14 mm from a seed this close); the worst
// point is then solved again by kin::forward to full convergence.
TableCheck build_table(const kin::Geometry& g, const StraightLinePath& path, double s0, double s1, int segments,
                       const MovePlan& plan, const LegSteps& motor_base, const Tolerance& tolerance, CamMove& cam) {
  cam.s_begin = s0;
  cam.s_end = s1;
  cam.segments = segments;
  cam.leg_mm.resize(segments + 1);
  cam.motor_steps.resize(segments + 1);
  cam.encoder_counts.resize(segments + 1);
  TableCheck check;
  LinearizedPose previous, current;
  double worst_excess = -1, worst_s = 0;
  kin::LegVector worst_legs = kin::LegVector::Zero();
  for (int k = 0; k <= segments; ++k) {
    const double s = s0 + (s1 - s0) * k / segments;
    cam.leg_mm[k] = path.leg_positions(s);
    current = LinearizedPose(g, path, s);
    kin::LegVector rounding_mm;
    for (int i = 0; i < kin::kLegs; ++i) {
      const double exact = cam.leg_mm[k][i] * plan.steps_per_mm;
      const std::int64_t whole = round_to_int(exact);
      cam.motor_steps[k][i] = motor_base[i] + whole;
      cam.encoder_counts[k][i] = round_to_int(cam.leg_mm[k][i] * plan.counts_per_mm);
      rounding_mm[i] = (double(whole) - exact) / plan.steps_per_mm;
      check.rounding_steps = std::max(check.rounding_steps, std::abs(double(whole) - exact));
    }
    take_max(check.rounding, current.of(rounding_mm));
    if (k == 0) {
      previous = current;
      continue;
    }
    for (int p = 1; p <= kVerifyPointsPerSegment; ++p) {
      const double u = double(p) / (kVerifyPointsPerSegment + 1);
      const double s_here = s0 + (s1 - s0) * (k - 1 + u) / segments;
      const kin::LegVector legs = (1 - u) * cam.leg_mm[k - 1] + u * cam.leg_mm[k];
      const kin::LegVector error = legs - path.leg_positions(s_here);
      check.leg_error_mm = std::max(check.leg_error_mm, error.cwiseAbs().maxCoeff());
      const PoseDeviation e = (u <= 0.5 ? previous : current).of(error);
      take_max(check.interpolation, e);
      const double x = std::max(e.translation_mm / tolerance.translation_mm, e.rotation_rad / tolerance.rotation_rad);
      if (x > worst_excess) worst_excess = x, worst_s = s_here, worst_legs = legs;
    }
    previous = current;
  }
  if (worst_excess >= 0) take_max(check.interpolation, pose_error(g, path, worst_s, worst_legs));
  return check;
}

bool within(const PoseDeviation& d, const Tolerance& t) {
  return d.translation_mm <= t.translation_mm && d.rotation_rad <= t.rotation_rad;
}

double excess(const PoseDeviation& d, const Tolerance& t) {
  return std::max(d.translation_mm / t.translation_mm, d.rotation_rad / t.rotation_rad);
}

void fill_leg_motion(MovePlan& plan, const StraightLinePath& path, const LegSteps& motor_start,
                     const LegSteps& motor_base) {
  const kin::LegVector start = path.leg_positions(0), end = path.leg_positions(1);
  for (int i = 0; i < kin::kLegs; ++i) {
    LegMotion& leg = plan.legs[i];
    leg.start_mm = start[i];
    leg.end_mm = end[i];
    leg.start_counts = round_to_int(start[i] * plan.counts_per_mm);
    leg.end_counts = round_to_int(end[i] * plan.counts_per_mm);
    leg.start_steps = motor_start[i];
    leg.end_steps = motor_base[i] + round_to_int(end[i] * plan.steps_per_mm);
  }
}

}  // namespace

PlanResult plan_move(const config::HexapodConfig& config, const kin::Pose& from, const kin::Pose& to,
                     const PlanRequest& request) {
  PlanResult result;
  const Resolved resolved = resolve_request(config, from, to, request, result.reasons);
  if (!result.reasons.empty()) {
    result.status = PlanStatus::invalid_request;
    return result;
  }
  const kin::Geometry& g = config.geometry;
  const LegLimits& limits = resolved.limits;
  MovePlan& plan = result.plan;
  plan.from = from;
  plan.to = to;
  plan.pivot = resolved.pivot;
  plan.mode = request.mode;
  plan.profile = request.profile;
  plan.counts_per_mm = config.legs.encoder_counts_per_mm;
  plan.steps_per_mm = config.legs.motor_steps_per_mm;
  plan.max_leg_speed = limits.speed;
  plan.max_leg_acceleration = limits.acceleration;
  plan.max_leg_jerk = request.profile == ProfileKind::s_curve ? limits.jerk : 0;

  const StraightLinePath path(g, from, to, resolved.pivot);
  const PathGrid grid = sample_grid(path, 0, 1, kGridIntervals);
  check_workspace(config, path, grid, result.reasons);
  if (!result.reasons.empty()) {
    result.status = PlanStatus::unreachable;
    return result;
  }

  LegSteps motor_start{};
  const kin::LegVector start_legs = grid.legs[0].position;
  for (int i = 0; i < kin::kLegs; ++i) {
    motor_start[i] = request.motor_start_steps ? (*request.motor_start_steps)[i]
                                               : round_to_int(start_legs[i] * plan.steps_per_mm);
  }
  leg_directions(grid, request.backlash, plan);
  double largest_change = 0;
  for (int i = 0; i < kin::kLegs; ++i) {
    const double change = std::abs(grid.legs.back().position[i] - start_legs[i]);
    largest_change = std::max(largest_change, change);
    plan.lower_bound_s = std::max(plan.lower_bound_s, rest_to_rest_time(request.profile, change, limits.speed,
                                                                        limits.acceleration, limits.jerk));
  }
  if (path.delta().isZero(0.0) || largest_change <= kMotionDeadBand) {
    // Nothing to move: a valid plan of no duration (legs where they are).
    fill_leg_motion(plan, path, motor_start, LegSteps{});
    for (int i = 0; i < kin::kLegs; ++i) plan.legs[i].end_steps = motor_start[i];
    plan.end_directions = request.backlash.last_direction;
    result.status = PlanStatus::ok;
    return result;
  }

  plan_take_up(config, limits, request.backlash, plan);
  // Motor = leg in steps + the drive's offset (start motor minus start leg) + take-up.
  LegSteps motor_base{};
  for (int i = 0; i < kin::kLegs; ++i) {
    motor_base[i] = motor_start[i] - round_to_int(start_legs[i] * plan.steps_per_mm) + plan.take_up.steps[i];
  }
  fill_leg_motion(plan, path, motor_start, motor_base);

  const PoseDeviation gain = leg_error_gain(g, path);
  const LegLimits planned = with_margin(limits);

  if (request.mode == ExecutionMode::pvt) {
    const SigmaLimits sl = scale_to_legs(grid, request.profile, planned);
    const PvtBuildResult pvt = build_pvt_move(g, path, request.profile, sl, limits, request.tolerance,
                                              motor_base, plan);
    if (!pvt.ok) {
      result.status = PlanStatus::tolerance_unreachable;
      result.reasons.push_back(Reason{Problem::tolerance_not_met, Where::path, 0, -1, pvt.deviation_ratio, 1, "",
                                      pvt.error});
      return result;
    }
    plan.max_rounding_steps = pvt.rounding_steps;
    // At the knots exactly, plus the bound of the velocity rounding in between.
    plan.rounding_deviation = {pvt.knot_rounding.translation_mm + gain.translation_mm * pvt.velocity_rounding_steps /
                                                                   plan.steps_per_mm,
                               pvt.knot_rounding.rotation_rad + gain.rotation_rad * pvt.velocity_rounding_steps /
                                                                 plan.steps_per_mm};
  } else {
    const CurvatureEffect curvature = curvature_effect(g, path, grid);
    const double per_unit = segments_per_unit_s(curvature, request.tolerance);
    int needed = std::max(request.min_segments, int(std::ceil(std::min(per_unit, 1e9))));
    bool done = false;
    for (int attempt = 0; attempt < 6 && !done; ++attempt) {
      const int pieces = (needed + request.max_segments - 1) / request.max_segments;
      if (pieces > request.max_cam_moves) {
        result.status = PlanStatus::tolerance_unreachable;
        result.reasons.push_back(Reason{
            Problem::tolerance_not_met, Where::path, 0, -1, double(needed),
            double(request.max_segments) * request.max_cam_moves, "segments",
            fmt::format("the tolerance ({} nm, {} nrad) needs {} table segments, more than {} cam moves of {} "
                        "segments hold",
                        number(request.tolerance.translation_mm * 1e6), number(request.tolerance.rotation_rad * 1e9),
                        needed, request.max_cam_moves, request.max_segments)});
        return result;
      }
      const int segments = std::max(request.min_segments, (needed + pieces - 1) / pieces);
      plan.cam_moves.assign(pieces, CamMove{});
      PoseDeviation worst;
      plan.interpolation_leg_error_mm = 0;
      plan.max_rounding_steps = 0;
      plan.rounding_deviation = PoseDeviation{};
      for (int p = 0; p < pieces; ++p) {
        const TableCheck c = build_table(g, path, double(p) / pieces, double(p + 1) / pieces, segments, plan,
                                         motor_base, request.tolerance, plan.cam_moves[p]);
        take_max(worst, c.interpolation);
        take_max(plan.rounding_deviation, c.rounding);
        plan.interpolation_leg_error_mm = std::max(plan.interpolation_leg_error_mm, c.leg_error_mm);
        plan.max_rounding_steps = std::max(plan.max_rounding_steps, c.rounding_steps);
      }
      plan.interpolation_deviation = worst;
      if (within(worst, request.tolerance)) {
        done = true;
      } else {
        // Error falls with the square of the segment count.
        const double factor = std::sqrt(std::min(excess(worst, request.tolerance), 1e6)) * 1.05;
        needed = std::max(needed + pieces, int(std::ceil(needed * factor)));
      }
    }
    if (!done) {
      result.status = PlanStatus::tolerance_unreachable;
      result.reasons.push_back(Reason{
          Problem::tolerance_not_met, Where::path, 0, -1, excess(plan.interpolation_deviation, request.tolerance), 1,
          "", fmt::format("the interpolation error {} nm, {} nrad stays above the tolerance",
                          number(plan.interpolation_deviation.translation_mm * 1e6),
                          number(plan.interpolation_deviation.rotation_rad * 1e9))});
      return result;
    }

    double start_time = plan.take_up.duration_s;
    double best_ratio = -1;
    for (CamMove& cam : plan.cam_moves) {
      const PathGrid piece = plan.cam_moves.size() == 1
                                 ? grid
                                 : sample_grid(path, cam.s_begin, cam.s_end,
                                               std::max(32, kGridIntervals / int(plan.cam_moves.size())));
      SigmaLimits sl = scale_to_legs(piece, request.profile, planned);
      const LimitCheck check = fit_to_limits(path, cam.s_begin, cam.s_end, sl, limits, [&](const SigmaLimits& l) {
        cam.master = make_master(request.profile, l, cam.segments, cam.interval_counts);
        return cam.master.profile.distance_scaled(1.0 / double(cam.master.distance_counts));
      });
      if (check.ratio > kLimitMargin) {
        result.status = PlanStatus::invalid_request;
        result.reasons.push_back(Reason{Problem::invalid_limit, Where::path, cam.s_begin, check.leg, check.ratio, 1,
                                        "", fmt::format("no master profile within the controller's ranges keeps "
                                                        "leg {} within its {} limit",
                                                        check.leg + 1, check.quantity)});
        return result;
      }
      cam.start_time_s = start_time;
      cam.duration_s = cam.master.profile.duration();
      start_time += cam.duration_s;
      plan.segments += cam.segments;
      for (int i = 0; i < kin::kLegs; ++i) {
        LegMotion& leg = plan.legs[i];
        leg.max_speed = std::max(leg.max_speed, check.max_speed[i]);
        leg.max_acceleration = std::max(leg.max_acceleration, check.max_acceleration[i]);
        leg.max_jerk = std::max(leg.max_jerk, check.max_jerk[i]);
      }
      if (check.ratio > best_ratio) {
        best_ratio = check.ratio;
        plan.limiting_leg = check.leg;
        plan.limiting_quantity = check.quantity;
      }
    }
    plan.duration_s = start_time;
  }
  plan.predicted_deviation = {plan.interpolation_deviation.translation_mm + plan.rounding_deviation.translation_mm,
                              plan.interpolation_deviation.rotation_rad + plan.rounding_deviation.rotation_rad};
  result.status = PlanStatus::ok;
  return result;
}

}  // namespace hexapod::motion
