#pragma once
// Rest-to-rest motion profiles of one coordinate (the path parameter, a master axis,
// a leg): piecewise-polynomial plain values. A trapezoid has phases of constant
// acceleration; an S-curve has phases of constant jerk. Position runs from 0 to
// `distance`; before 0 the profile is at rest at 0, after its duration at rest at
// `distance`.
#include <array>
#include <string_view>

namespace hexapod::motion {

enum class ProfileKind {
  trapezoid,  // time-optimal under speed and acceleration limits (a triangle when the speed is not reached)
  s_curve,    // time-optimal under speed, acceleration and jerk limits (7 phases)
};
std::string_view to_string(ProfileKind kind);

struct ProfilePhase {
  double start_time = 0;    // s, from the profile's start
  double duration = 0;      // s
  double position = 0;      // units, at the phase start
  double velocity = 0;      // units/s, at the phase start
  double acceleration = 0;  // units/s^2, at the phase start
  double jerk = 0;          // units/s^3, constant within the phase (0 in a trapezoid)
};

struct Profile {
  ProfileKind kind = ProfileKind::trapezoid;
  double distance = 0;  // units, >= 0
  std::array<ProfilePhase, 7> phases{};
  int phase_count = 0;  // phases[0, phase_count) are used; zero for a null move

  double duration() const;             // s
  double position(double t) const;     // units, t in s (clamped to the profile)
  double velocity(double t) const;     // units/s
  double acceleration(double t) const; // units/s^2; at a phase boundary the later phase's value
  double jerk(double t) const;         // units/s^3

  double peak_velocity() const;      // units/s
  double peak_acceleration() const;  // units/s^2, largest positive acceleration
  double peak_deceleration() const;  // units/s^2, largest braking, as a positive number
  double peak_jerk() const;          // units/s^3, largest |jerk|

  // The same motion in other units: position, velocity, ... multiplied by `factor`.
  Profile distance_scaled(double factor) const;
  // The same shape, `factor` times slower: speeds /factor, accelerations /factor^2, jerks /factor^3.
  Profile time_scaled(double factor) const;
};

// Time-optimal rest-to-rest trapezoid (triangle when max_velocity is not reached).
// All limits > 0, distance >= 0.
Profile trapezoid_profile(double distance, double max_velocity, double max_acceleration,
                          double max_deceleration);
inline Profile trapezoid_profile(double distance, double max_velocity, double max_acceleration) {
  return trapezoid_profile(distance, max_velocity, max_acceleration, max_acceleration);
}

// Time-optimal rest-to-rest jerk-limited S-curve with equal acceleration and braking.
Profile s_curve_profile(double distance, double max_velocity, double max_acceleration, double max_jerk);

// Profiles given by their phase durations (s), the limits following from the distance:
// used to put phase boundaries on a controller's sample clock. Each limit falls when a
// duration grows, so rounding durations up never raises a limit.
Profile trapezoid_from_durations(double distance, double accelerate_s, double cruise_s, double decelerate_s);
Profile s_curve_from_durations(double distance, double jerk_s, double constant_acceleration_s, double cruise_s);

// The durations those two take back from a profile of their kind.
struct TrapezoidDurations {
  double accelerate_s = 0, cruise_s = 0, decelerate_s = 0;
};
TrapezoidDurations trapezoid_durations(const Profile& trapezoid);
struct SCurveDurations {
  double jerk_s = 0, constant_acceleration_s = 0, cruise_s = 0;
};
SCurveDurations s_curve_durations(const Profile& s_curve);

// Duration (s) of the time-optimal rest-to-rest move of |distance| under the limits
// (jerk used by s_curve only).
double rest_to_rest_time(ProfileKind kind, double distance, double max_velocity, double max_acceleration,
                         double max_jerk);

}  // namespace hexapod::motion
