#include "device_readings.hpp"

#include <cmath>

#include "device_parts.hpp"

namespace hexapod::dev {

double Readout::axis(int a, double axis_value) const {
  return on_grid(to_protocol(a, axis_value), decimal_grid(to_protocol(a, config_.axes[a].resolution / 10)));
}

Json Readout::pose(const SetPoint& place, const Pose& about_pivot) const {
  const PoseVector v = place.axes_of(about_pivot).vector();
  Json out = Json::array();
  for (int a = 0; a < 6; ++a) out.push_back(axis(a, v[a]));
  return out;
}

Json Readout::machine_pose(const SetPoint& place, const Pose& about_pivot) const {
  const PoseVector mp = kin::platform_in_machine(about_pivot, place.pivot()).to_pose().vector();
  Json out = Json::array();
  for (int a = 0; a < 6; ++a) out.push_back(axis(a, mp[a]));
  return out;
}

Json Readout::legs(const LegVector& v) const {
  Json out = Json::array();
  for (int i = 0; i < 6; ++i) out.push_back(on_grid(v[i], config_.legs.encoder_counts_per_mm));
  return out;
}

Json Readout::recorder_row(const RecorderRow& r) const {
  Json row = Json::array({r.time, r.plan_time >= 0 ? Json(r.plan_time) : Json(nullptr)});
  for (int a = 0; a < 6; ++a) row.push_back(axis(a, r.axes[a]));
  for (int a = 0; a < 6; ++a) row.push_back(axis(a, r.set_axes[a]));
  for (int i = 0; i < 6; ++i) row.push_back(on_grid(r.encoder[i], config_.legs.encoder_counts_per_mm));
  for (int i = 0; i < 6; ++i) row.push_back(on_grid(r.leg_error[i], 100 * config_.legs.encoder_counts_per_mm));
  return row;
}

AxisBands Readout::bands(int a, const PoseVector& tolerance) const {
  const auto& r = config_.workspace.axes[a];
  const double span = r.max - r.min;
  return {r.min + 0.05 * span, r.max - 0.05 * span, r.min - tolerance[a], r.max + tolerance[a]};
}

AttributeReading reading(const DeviceParts& d) {
  AttributeReading out;
  out.time = d.latest.have ? d.latest.estimate.wall_time : wall_clock_now();
  return out;
}

bool positions_unknown(const DeviceParts& d) { return d.latest.stale || !d.homed(); }

Quality quality_of_estimate(const DeviceParts& d) {
  return !d.latest.valid() || positions_unknown(d) ? Quality::INVALID
         : d.status.moving()                        ? Quality::CHANGING
                                                    : Quality::VALID;
}

AxisBands bands(const DeviceParts& d, int a) { return d.readout.bands(a, d.supervisor.static_thresholds().pose); }

Quality axis_quality(const DeviceParts& d, int a) {
  if (!d.latest.valid() || positions_unknown(d)) return Quality::INVALID;
  // Only the axes the present path changes: a per-axis client sees the others at rest.
  if (axis_moving(d, a)) return Quality::CHANGING;
  const auto b = bands(d, a);
  const double internal = d.estimate().pose.vector()[a];
  const auto& limits = d.settings.user_limits;
  const double user_excess = std::abs(limits.excess(user_axes(d.estimate().pose, d.place.frames()))[a]);
  const double tolerance = to_protocol(a, d.supervisor.static_thresholds().pose[a]);
  if (internal > b.max_alarm || internal < b.min_alarm || user_excess > tolerance) return Quality::ALARM;
  if (internal > b.max_warning || internal < b.min_warning) return Quality::WARNING;
  return Quality::VALID;
}

bool axis_moving(const DeviceParts& d, int a) { return d.status.moving() && d.moves.axis_moving(a); }

Quality position_quality(const DeviceParts& d) {
  auto severity = [](Quality q) {
    switch (q) {
      case Quality::INVALID: return 4;
      case Quality::ALARM: return 3;
      case Quality::WARNING: return 2;
      case Quality::CHANGING: return 1;
      case Quality::VALID: return 0;
    }
    return 0;
  };
  Quality worst = Quality::VALID;
  for (int a = 0; a < 6; ++a) {
    const Quality q = axis_quality(d, a);
    if (severity(q) > severity(worst)) worst = q;
  }
  return worst;
}

AttributeReading legs_reading(const DeviceParts& d, Json value) {
  AttributeReading out = reading(d);
  out.value = std::move(value);
  out.quality = positions_unknown(d) ? Quality::INVALID : d.status.moving() ? Quality::CHANGING : Quality::VALID;
  return out;
}

std::optional<Error> place_refusal(const DeviceParts& d) {
  if (auto refusal = d.status.refusal(Gate::place)) return refusal;
  if (!d.homed()) return Error{reason::kNotHomed, "the platform is not homed (leg positions unknown): send Home first"};
  if (d.latest.stale || !d.latest.valid())
    return Error{reason::kNotAllowed, std::string("the pose estimate is INVALID (forward kinematics ") +
                                          std::string(kin::to_string(d.estimate().status)) +
                                          (d.latest.stale ? ", the controller cannot be read" : "") +
                                          "): the platform's place is not known"};
  if (!d.place.known()) return Error{reason::kNotAllowed, "no set point yet: wait for the first reading of the legs"};
  return std::nullopt;
}

bool place_known(const DeviceParts& d) { return d.place.known() && d.homed() && !d.latest.stale; }

}  // namespace hexapod::dev
