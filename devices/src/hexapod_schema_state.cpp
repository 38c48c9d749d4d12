#include <spdlog/spdlog.h>

#include "hexapod_schema.hpp"

namespace hexapod::dev {

namespace {

Json diagnostics(const DeviceParts& d) {
  const EstimatorStats& stats = d.latest.stats;
  const Estimate& e = d.estimate();
  return Json{{"estimator",
               {{"solves", stats.solves},
                {"failures", stats.failures},
                {"rate_hz", stats.rate_hz},
                {"last_solve_us", stats.last_solve_seconds * 1e6},
                {"mean_solve_us", stats.mean_solve_seconds * 1e6},
                {"max_solve_us", stats.max_solve_seconds * 1e6},
                {"last_status", kin::to_string(e.status)},
                {"last_iterations", e.iterations},
                {"last_residual_mm", e.residual}}},
              {"supervisor", d.supervisor.diagnostics()},
              {"drive", d.drive->describe()}};
}

// What a client needs to draw the hexapod to scale (the web panel's 3D view): fixed.
Json geometry(const DeviceParts& d) {
  const kin::Geometry& g = d.config.geometry;
  auto points = [](const auto& joints) {
    Json out = Json::array();
    for (const auto& p : joints) out.push_back(Json{p.x(), p.y(), p.z()});
    return out;
  };
  return Json{{"base_joints_mm", points(g.base_joints)},
              {"plate_joints_mm", points(g.plate_joints)},
              {"home_height_mm", g.home_height},
              {"length_at_zero_mm", legs_json(g.length_at_zero)},
              {"stroke_min_mm", legs_json(g.stroke_min)},
              {"stroke_max_mm", legs_json(g.stroke_max)},
              {"reverse_limit_switch_mm", legs_json(d.config.legs.reverse_limit_switch)},
              {"forward_limit_switch_mm", legs_json(d.config.legs.forward_limit_switch)}};
}

}  // namespace

void declare_state_rows(DeviceParts& d) {
  DeviceSchema& schema = d.schema;
  schema.add_attribute(info("homed", "bool", "", "leg positions are known (homed in this power cycle)"), [&d] {
    AttributeReading out = reading(d);
    out.value = d.homed();
    if (d.latest.stale) out.quality = Quality::INVALID;  // the controller's flag cannot be read now
    return out;
  }).answers_at_once();
  schema.add_attribute(info("State", "state", "", "device state"), value_of(d, [&d] { return to_string(d.status.state()); })).answers_at_once();
  schema.add_attribute(info("Status", "string", "", "device status text"), value_of(d, [&d] { return d.status.status(); })).answers_at_once();
  schema.add_attribute(
      info("limit_switches", "string[6]", "", "per leg: 'none', or 'reverse' or 'forward' when that switch is active"),
      [&d] {
        AttributeReading out = reading(d);
        Json s = Json::array();
        const LegReadings& legs = d.estimate().legs;
        for (int i = 0; i < 6; ++i)
          s.push_back(legs.reverse_limit[i] ? "reverse" : legs.forward_limit[i] ? "forward" : "none");
        out.value = s;
        if (d.latest.stale) out.quality = Quality::INVALID;
        return out;
      }).answers_at_once();
  schema.add_attribute(info("estimate_rate", "double", "Hz", "achieved rate of the forward-kinematics worker"),
                       value_of(d, [&d] { return d.latest.stats.rate_hz; })).answers_at_once();
  schema.add_attribute(
      info("fk_solve_time", "double", "us", "last forward-kinematics solve time (mean and max in diagnostics)"),
      value_of(d, [&d] { return d.latest.stats.last_solve_seconds * 1e6; })).answers_at_once();
  schema.add_attribute(info("diagnostics", "json", "", "estimator, supervisor and drive statistics"),
                       value_of(d, [&d] { return diagnostics(d); }));
  schema.add_attribute(info("move", "json", "", "the active or last move: plan, phase, corrections"),
                       value_of(d, [&d] { return d.supervisor.move_json(); })).answers_at_once();
  schema.add_attribute(
      info("geometry", "json", "",
           "the hexapod as configured, to draw it: base_joints_mm (base frame), plate_joints_mm (platform frame), "
           "home_height_mm, and per leg length_at_zero_mm, stroke_min_mm, stroke_max_mm and the limit switches' deltas"),
      value_of(d, [&d] { return geometry(d); })).answers_at_once();
  schema.add_attribute(info("faults", "json", "", "the last faults, oldest first: [{time, cause, kind: link|hexapod}]"),
                       value_of(d, [&d] { return d.status.faults_json(); })).answers_at_once();
  // The data recorder (PI's DRC/DRR?) and fly scans (docs/fly-scans.md).
  schema.add_attribute(
      info("recorder", "json", "",
           "the data recorder: on, rows, capacity, seconds, oldest and newest row time (s, drive clock)"),
      value_of(d, [&d] { return d.recorder.status_json(d.fly.running()); })).answers_at_once();
  schema.add_attribute(info("fly_scan", "json", "",
                            "the running or last fly scan: state, run-up, and per trigger its time (s from the first "
                            "trigger) and the axes then"),
                       value_of(d, [&d] { return d.fly.result(); })).answers_at_once();
}

}  // namespace hexapod::dev
