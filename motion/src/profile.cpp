#include "hexapod/motion/profile.hpp"

#include <algorithm>
#include <cmath>
#include <tuple>

namespace hexapod::motion {

std::string_view to_string(ProfileKind kind) {
  switch (kind) {
    case ProfileKind::trapezoid: return "trapezoid";
    case ProfileKind::s_curve: return "s_curve";
  }
  return "unknown";
}

namespace {

struct PhaseState {
  double position, velocity, acceleration;
};

PhaseState state_at(const ProfilePhase& p, double tau) {
  const double t2 = tau * tau;
  return {p.position + p.velocity * tau + 0.5 * p.acceleration * t2 + p.jerk * t2 * tau / 6.0,
          p.velocity + p.acceleration * tau + 0.5 * p.jerk * t2, p.acceleration + p.jerk * tau};
}

// Appends phases whose position and velocity continue from the previous one. The
// acceleration at a phase's start is given (a trapezoid switches it), the jerk too.
class PhaseBuilder {
 public:
  explicit PhaseBuilder(Profile& profile) : profile_(profile) { profile_.phase_count = 0; }
  void add(double duration, double start_acceleration, double jerk) {
    ProfilePhase phase;
    phase.start_time = time_;
    phase.duration = std::max(0.0, duration);
    phase.position = position_;
    phase.velocity = velocity_;
    phase.acceleration = start_acceleration;
    phase.jerk = jerk;
    const PhaseState end = state_at(phase, phase.duration);
    time_ += phase.duration;
    position_ = end.position;
    velocity_ = end.velocity;
    acceleration_ = end.acceleration;
    profile_.phases[profile_.phase_count++] = phase;
  }
  double acceleration() const { return acceleration_; }

 private:
  Profile& profile_;
  double time_ = 0, position_ = 0, velocity_ = 0, acceleration_ = 0;
};

int phase_index(const Profile& p, double t) {
  int i = 0;
  while (i + 1 < p.phase_count && t >= p.phases[i + 1].start_time) ++i;
  return i;
}

}  // namespace

double Profile::duration() const {
  if (phase_count == 0) return 0;
  const ProfilePhase& last = phases[phase_count - 1];
  return last.start_time + last.duration;
}

double Profile::position(double t) const {
  if (phase_count == 0 || t <= 0) return 0;
  if (t >= duration()) return distance;
  const ProfilePhase& p = phases[phase_index(*this, t)];
  return state_at(p, t - p.start_time).position;
}

double Profile::velocity(double t) const {
  if (phase_count == 0 || t < 0 || t > duration()) return 0;
  const ProfilePhase& p = phases[phase_index(*this, t)];
  return state_at(p, t - p.start_time).velocity;
}

double Profile::acceleration(double t) const {
  if (phase_count == 0 || t < 0 || t > duration()) return 0;
  const ProfilePhase& p = phases[phase_index(*this, t)];
  return state_at(p, t - p.start_time).acceleration;
}

double Profile::jerk(double t) const {
  if (phase_count == 0 || t < 0 || t > duration()) return 0;
  return phases[phase_index(*this, t)].jerk;
}

double Profile::peak_velocity() const {
  double peak = 0;
  for (int i = 0; i < phase_count; ++i) {
    peak = std::max(peak, std::abs(phases[i].velocity));
    peak = std::max(peak, std::abs(state_at(phases[i], phases[i].duration).velocity));
  }
  return peak;
}

double Profile::peak_acceleration() const {
  double peak = 0;
  for (int i = 0; i < phase_count; ++i) {
    if (phases[i].duration <= 0) continue;
    peak = std::max({peak, phases[i].acceleration, state_at(phases[i], phases[i].duration).acceleration});
  }
  return peak;
}

double Profile::peak_deceleration() const {
  double peak = 0;
  for (int i = 0; i < phase_count; ++i) {
    if (phases[i].duration <= 0) continue;
    peak = std::max({peak, -phases[i].acceleration, -state_at(phases[i], phases[i].duration).acceleration});
  }
  return peak;
}

double Profile::peak_jerk() const {
  double peak = 0;
  for (int i = 0; i < phase_count; ++i) {
    if (phases[i].duration > 0) peak = std::max(peak, std::abs(phases[i].jerk));
  }
  return peak;
}

Profile Profile::distance_scaled(double factor) const {
  Profile out = *this;
  out.distance *= factor;
  for (int i = 0; i < phase_count; ++i) {
    ProfilePhase& p = out.phases[i];
    p.position *= factor;
    p.velocity *= factor;
    p.acceleration *= factor;
    p.jerk *= factor;
  }
  return out;
}

Profile Profile::time_scaled(double factor) const {
  Profile out = *this;
  for (int i = 0; i < phase_count; ++i) {
    ProfilePhase& p = out.phases[i];
    p.start_time *= factor;
    p.duration *= factor;
    p.velocity /= factor;
    p.acceleration /= factor * factor;
    p.jerk /= factor * factor * factor;
  }
  return out;
}

Profile trapezoid_from_durations(double distance, double t1, double t2, double t3) {
  Profile out;
  out.kind = ProfileKind::trapezoid;
  out.distance = distance;
  if (!(distance > 0)) return out;
  const double v = distance / (0.5 * t1 + t2 + 0.5 * t3);
  PhaseBuilder b(out);
  b.add(t1, t1 > 0 ? v / t1 : 0, 0);
  b.add(t2, 0, 0);
  b.add(t3, t3 > 0 ? -v / t3 : 0, 0);
  return out;
}

Profile trapezoid_profile(double distance, double v, double a1, double a2) {
  if (!(distance > 0)) return trapezoid_from_durations(0, 0, 0, 0);
  const double d_acc = v * v / (2 * a1);
  const double d_dec = v * v / (2 * a2);
  if (d_acc + d_dec <= distance) {
    return trapezoid_from_durations(distance, v / a1, (distance - d_acc - d_dec) / v, v / a2);
  }
  const double peak = std::sqrt(2 * distance * a1 * a2 / (a1 + a2));
  return trapezoid_from_durations(distance, peak / a1, 0, peak / a2);
}

Profile s_curve_from_durations(double distance, double tj, double ta, double tv) {
  Profile out;
  out.kind = ProfileKind::s_curve;
  out.distance = distance;
  if (!(distance > 0) || !(tj > 0)) return out;
  const double j = distance / (tj * (tj + ta) * (2 * tj + ta + tv));
  PhaseBuilder b(out);
  b.add(tj, 0, j);
  b.add(ta, b.acceleration(), 0);
  b.add(tj, b.acceleration(), -j);
  b.add(tv, 0, 0);
  b.add(tj, 0, -j);
  b.add(ta, b.acceleration(), 0);
  b.add(tj, b.acceleration(), j);
  return out;
}

Profile s_curve_profile(double distance, double v, double a, double j) {
  if (!(distance > 0)) return s_curve_from_durations(0, 0, 0, 0);
  // The acceleration phase that reaches speed `peak`: (jerk time, constant-acceleration time).
  const auto shape = [&](double peak) -> std::pair<double, double> {
    if (peak * j >= a * a) return {a / j, peak / a - a / j};
    return {std::sqrt(peak / j), 0.0};
  };
  auto [tj, ta] = shape(v);
  const double d_accelerate = v * (2 * tj + ta) / 2;
  if (2 * d_accelerate <= distance) {
    return s_curve_from_durations(distance, tj, ta, (distance - 2 * d_accelerate) / v);
  }
  // The speed is not reached: the fastest peak with no cruise, d = peak (2 tj + ta).
  double peak = a / 2 * (-a / j + std::sqrt(a * a / (j * j) + 4 * distance / a));
  if (peak * j < a * a) peak = std::cbrt(distance * std::sqrt(j) / 2.0 * distance * std::sqrt(j) / 2.0);
  std::tie(tj, ta) = shape(peak);
  return s_curve_from_durations(distance, tj, ta, 0);
}

TrapezoidDurations trapezoid_durations(const Profile& p) {
  TrapezoidDurations d;
  if (p.phase_count == 3) {
    d.accelerate_s = p.phases[0].duration;
    d.cruise_s = p.phases[1].duration;
    d.decelerate_s = p.phases[2].duration;
  }
  return d;
}

SCurveDurations s_curve_durations(const Profile& p) {
  SCurveDurations d;
  if (p.phase_count == 7) {
    d.jerk_s = p.phases[0].duration;
    d.constant_acceleration_s = p.phases[1].duration;
    d.cruise_s = p.phases[3].duration;
  }
  return d;
}

double rest_to_rest_time(ProfileKind kind, double distance, double v, double a, double j) {
  distance = std::abs(distance);
  if (kind == ProfileKind::s_curve) return s_curve_profile(distance, v, a, j).duration();
  return trapezoid_profile(distance, v, a).duration();
}

}  // namespace hexapod::motion
