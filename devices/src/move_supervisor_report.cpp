// What the supervisor tells: its thresholds (kept in the properties and restored), the
// move's report (move_json), its diagnostics, and the texts of a platform off its line.
#include <fmt/format.h>

#include <stdexcept>

#include "hexapod/devices/move_supervisor.hpp"
#include "move_checks.hpp"
#include "plan_adapter.hpp"
#include "supervised_move.hpp"

namespace hexapod::dev {

Json MoveSupervisor::thresholds_json() const {
  auto one = [](const config::Thresholds& t) {
    Json pose = Json::array();
    for (int a = 0; a < 6; ++a) pose.push_back(t.pose[a] * (a >= 3 ? 1e6 : 1e3));
    return Json{{"pose_um_urad", pose}, {"leg_um", t.leg * 1e3}};
  };
  return Json{{"static", one(static_)}, {"dynamic", one(dynamic_)}};
}

void MoveSupervisor::restore_thresholds(const Json& j) {
  auto one = [](const Json& s, config::Thresholds& t) {
    const auto pose = s.at("pose_um_urad").get<std::array<double, 6>>();
    const double leg = s.at("leg_um").get<double>();
    config::Thresholds parsed;
    for (int a = 0; a < 6; ++a) {
      if (!(pose[a] > 0)) throw std::runtime_error("thresholds must be > 0");
      parsed.pose[a] = pose[a] * (a >= 3 ? 1e-6 : 1e-3);
    }
    if (!(leg > 0)) throw std::runtime_error("thresholds must be > 0");
    parsed.leg = leg * 1e-3;
    t = parsed;
  };
  one(j.at("static"), static_);
  one(j.at("dynamic"), dynamic_);
}

std::pair<double, int> MoveSupervisor::off_line(const Estimate& e) const {
  const SupervisedMove& a = *active_;
  if (!a.line_known) return {0.0, 0};
  return checks::off_segment(a.line_from, a.target, e.pose, dynamic_.pose);
}

std::optional<std::string> MoveSupervisor::rest_off_abandoned_line(const Estimate& e) {
  if (!abandoned_line_) return std::nullopt;
  const auto [worst, axis] =
      checks::off_segment(abandoned_line_->first, abandoned_line_->second, e.pose, dynamic_.pose);
  abandoned_line_.reset();
  return fmt::format("came to rest {} off the straight line of the move ({} the dynamic threshold {})",
                     checks::deviation_text(axis, worst * dynamic_.pose[axis]), worst <= 1.0 ? "within" : "BEYOND",
                     checks::deviation_text(axis, dynamic_.pose[axis]));
}

std::string MoveSupervisor::leg_fault_text(const Estimate& e) const {
  const SupervisedMove& a = *active_;
  const auto [worst, axis] = off_line(e);
  const kin::PoseVector threshold = dynamic_.pose;
  const std::string limit_text = kin::is_angular(axis) ? fmt::format("{:.1f} urad", threshold[axis] * 1e6)
                                                       : fmt::format("{:.1f} um", threshold[axis] * 1e3);
  return fmt::format(
      "leg {} does not follow its motor ({}): all legs stopped at once, {} off the straight line "
      "(dynamic threshold {}), so no retry. Check leg {} (stall, missed steps, encoder), then Init "
      "and Home (the encoders may be wrong, so the platform counts as not homed)",
      a.violating_leg + 1, a.violation, checks::deviation_text(axis, worst * threshold[axis]), limit_text,
      a.violating_leg + 1);
}

Json MoveSupervisor::move_json() const {
  if (!active_) return last_move_;
  const SupervisedMove& a = *active_;
  Json j{{"phase", to_string(phase_)},
         {"homing_step", to_string(a.homing ? a.homing->step() : HomingStep::none)},
         {"target", kin::pose_to_mm_deg(a.target)},
         {"corrections", a.corrections},
         {"recoveries", a.recoveries},
         {"retargets", a.retargets},
         {"max_dynamic_error_resolutions", a.max_dynamic_error},
         {"final_error_resolutions", a.final_error},
         {"max_leg_error_um", a.max_leg_error * 1e3}};
  if (a.plan) j["plan"] = plan::to_json(*a.plan);
  if (!a.via_times.empty()) {
    Json vias = Json::array();
    for (std::size_t k = 0; k < a.via_times.size(); ++k) {
      vias.push_back(
          {{"time_s", a.via_times[k]}, {"passed", k < a.vias_passed}, {"error_resolutions", a.via_errors[k]}});
    }
    j["via_points"] = vias;
  }
  return j;
}

Json MoveSupervisor::diagnostics() const {
  const HomingStep homing_step = active_ && active_->homing ? active_->homing->step() : HomingStep::none;
  return Json{{"phase", to_string(phase_)},
              {"homing_step", to_string(homing_step)},
              {"moves", counters_.moves},
              {"completed", counters_.completed},
              {"corrections", counters_.corrections},
              {"dynamic_recoveries", counters_.dynamic_recoveries},
              {"stops", counters_.stops},
              {"aborts", counters_.aborts},
              {"limit_hits", counters_.limit_hits},
              {"faults", counters_.faults},
              {"homings", counters_.homings},
              {"retargets", counters_.retargets},
              {"supervision_rate_hz", supervision_rate_hz()},
              {"thresholds", thresholds_json()}};
}

}  // namespace hexapod::dev
